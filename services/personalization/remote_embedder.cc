#include "services/personalization/remote_embedder.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/client/call_deadline.h"

namespace taaco {

absl::StatusOr<std::unique_ptr<RemoteEmbedder>> RemoteEmbedder::Connect(
    v1::ConceptScoring::StubInterface* stub, absl::Duration deadline) {
  std::unique_ptr<RemoteEmbedder> embedder(new RemoteEmbedder(stub, deadline));
  absl::StatusOr<v1::EmbedResponse> probe = embedder->Call({"probe"});
  if (!probe.ok()) return probe.status();
  embedder->name_ = probe->embedder();
  embedder->dimension_ = probe->dimension();
  if (embedder->dimension_ <= 0 || embedder->dimension_ > 65536) {
    return absl::InternalError(absl::StrCat("concept-scoring Embed: dimension ",
                                            embedder->dimension_));
  }
  return embedder;
}

absl::StatusOr<v1::EmbedResponse> RemoteEmbedder::Call(
    const std::vector<std::string>& texts) const {
  v1::EmbedRequest request;
  for (const std::string& text : texts) request.add_texts(text);
  grpc::ClientContext context;
  context.set_deadline(DeadlineIn(deadline_));
  v1::EmbedResponse response;
  const grpc::Status status = stub_->Embed(&context, request, &response);
  if (!status.ok()) {
    return absl::UnavailableError(
        absl::StrCat("concept-scoring Embed: ", status.error_message()));
  }
  if (response.embeddings_size() != static_cast<int>(texts.size())) {
    return absl::InternalError(
        "concept-scoring Embed: wrong number of vectors");
  }
  return response;
}

absl::StatusOr<std::vector<std::vector<float>>> RemoteEmbedder::Embed(
    const std::vector<std::string>& texts) const {
  std::vector<std::vector<float>> out;
  constexpr size_t kBatch = 1024;
  for (size_t begin = 0; begin < texts.size(); begin += kBatch) {
    const std::vector<std::string> chunk(
        texts.begin() + begin,
        texts.begin() + std::min(texts.size(), begin + kBatch));
    absl::StatusOr<v1::EmbedResponse> response = Call(chunk);
    if (!response.ok()) return response.status();
    if (response->embedder() != name_ || response->dimension() != dimension_) {
      return absl::FailedPreconditionError(
          absl::StrCat("concept-scoring switched embedder from ", name_, " to ",
                       response->embedder()));
    }
    for (const v1::Embedding& embedding : response->embeddings()) {
      // Every vector the model's width, every value finite: a NaN in a
      // concept's text embedding would poison every prediction.
      if (embedding.values_size() != dimension_) {
        return absl::InternalError(
            "concept-scoring Embed: a vector of the wrong width");
      }
      for (float value : embedding.values()) {
        if (!std::isfinite(value)) {
          return absl::InternalError(
              "concept-scoring Embed: a non-finite value");
        }
      }
      out.emplace_back(embedding.values().begin(), embedding.values().end());
    }
  }
  return out;
}

}  // namespace taaco
