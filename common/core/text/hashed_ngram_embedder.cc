#include "common/core/text/hashed_ngram_embedder.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/fnv_hash.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

uint64_t Fnv1a(absl::string_view text, uint64_t salt) {
  uint64_t hash = Fnv1a64(text, salt);
  // Final avalanche so that low bits depend on every byte.
  hash ^= hash >> 33;
  hash *= 0xff51afd7ed558ccdULL;
  hash ^= hash >> 33;
  return hash;
}

void AddFeature(absl::string_view feature, float weight,
                std::vector<float>& out) {
  const uint64_t hash = Fnv1a(feature, 0);
  const size_t bucket = hash % out.size();
  const float sign = (hash >> 63) ? -1.0f : 1.0f;
  out[bucket] += sign * weight;
}

}  // namespace

HashedNgramEmbedder::HashedNgramEmbedder(int dimension)
    : dimension_(dimension) {}

std::string HashedNgramEmbedder::name() const {
  return absl::StrCat("hashed-char-ngram-", dimension_);
}

std::vector<float> HashedNgramEmbedder::EmbedOne(absl::string_view text) const {
  std::vector<float> out(dimension_, 0.0f);
  const std::string normalized = NormalizeText(text);
  const std::string padded = absl::StrCat(" ", normalized, " ");
  for (int n = 3; n <= 5; ++n) {
    for (size_t i = 0; i + n <= padded.size(); ++i) {
      AddFeature(absl::string_view(padded).substr(i, n), 1.0f, out);
    }
  }
  // Whole words weigh more than pieces: they carry most of the meaning.
  for (absl::string_view word :
       absl::StrSplit(normalized, ' ', absl::SkipEmpty())) {
    AddFeature(absl::StrCat("w:", word), 3.0f, out);
  }
  double norm = 0;
  for (float v : out) norm += double{v} * v;
  if (norm > 0) {
    const float inv = static_cast<float>(1.0 / std::sqrt(norm));
    for (float& v : out) v *= inv;
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<float>>> HashedNgramEmbedder::Embed(
    const std::vector<std::string>& texts) const {
  std::vector<std::vector<float>> out;
  out.reserve(texts.size());
  for (const std::string& text : texts) out.push_back(EmbedOne(text));
  return out;
}

}  // namespace taaco
