#include "services/concept_scoring/concept_text_embedder.h"

#include <cmath>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/structured_log.h"
#include "common/util/text_normalization.h"

namespace taaco {

ConceptTextEmbedder::ConceptTextEmbedder(const OpenAiClientOptions& remote,
                                         ScoreCache* cache)
    : cache_(cache) {
  if (!remote.base_url.empty()) {
    remote_ = std::make_unique<OpenAiClient>(remote);
  }
}

absl::Status ConceptTextEmbedder::Embed(
    const google::protobuf::RepeatedPtrField<std::string>& texts,
    v1::EmbedResponse& response) {
  if (remote_ == nullptr) {
    response.set_embedder(hashed_.name());
    response.set_dimension(hashed_.dimension());
    for (const std::string& text : texts) {
      const std::vector<float> vector = hashed_.EmbedOne(text);
      response.add_embeddings()->mutable_values()->Add(vector.begin(),
                                                       vector.end());
    }
    return absl::OkStatus();
  }
  const std::string embedder = remote_->options().model;
  std::vector<std::optional<std::vector<float>>> vectors;
  std::vector<std::string> missing;
  std::vector<int> missing_index;
  for (int i = 0; i < texts.size(); ++i) {
    std::string normalized = NormalizeText(texts[i]);
    vectors.push_back(cache_->FindEmbedding(embedder, normalized));
    if (!vectors.back().has_value()) {
      missing.push_back(std::move(normalized));
      missing_index.push_back(i);
    }
  }
  if (!missing.empty()) {
    absl::StatusOr<std::vector<std::vector<float>>> fetched =
        remote_->Embed(missing);
    if (!fetched.ok()) {
      return absl::Status(
          absl::StatusCode::kUnavailable,
          absl::StrCat("embedding endpoint: ", fetched.status().message()));
    }
    const size_t width = (*fetched)[0].size();
    for (const auto& vector : vectors) {
      if (vector.has_value() && vector->size() != width) {
        return absl::Status(
            absl::StatusCode::kUnavailable,
            "embedding endpoint: vectors of a different width than "
            "the cached ones");
      }
    }
    for (size_t k = 0; k < missing.size(); ++k) {
      std::vector<float>& vector = (*fetched)[k];
      if (vector.size() != width) {
        return absl::Status(absl::StatusCode::kUnavailable,
                            "embedding endpoint: vectors of different widths");
      }
      double norm = 0;
      for (float v : vector) norm += static_cast<double>(v) * v;
      norm = std::sqrt(norm);
      if (!(norm > 0) || !std::isfinite(norm)) {
        return absl::Status(absl::StatusCode::kUnavailable,
                            "embedding endpoint: a zero or non-finite vector");
      }
      for (float& v : vector) v = static_cast<float>(v / norm);
      if (absl::Status stored =
              cache_->PutEmbedding(embedder, missing[k], vector);
          !stored.ok()) {
        Log(LogLevel::kWarning, "embedding_cache_write_failed",
            {{"error", std::string(stored.message())}});
      }
      vectors[missing_index[k]] = std::move(vector);
    }
  }
  response.set_embedder(embedder);
  response.set_dimension(static_cast<int>(vectors.front()->size()));
  for (const auto& vector : vectors) {
    response.add_embeddings()->mutable_values()->Add(vector->begin(),
                                                     vector->end());
  }
  return absl::OkStatus();
}

}  // namespace taaco
