#ifndef TAACO_COMMON_CORE_TEXT_HASHED_NGRAM_EMBEDDER_H_
#define TAACO_COMMON_CORE_TEXT_HASHED_NGRAM_EMBEDDER_H_

#include <string>
#include <vector>

#include "absl/strings/string_view.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

// Deterministic offline embedder: character 3-5-grams and whole words of the
// normalized text, hashed (FNV-1a) into `dimension` signed buckets, then
// L2-normalized. Texts that share words or word pieces ("steel mug", "mug")
// get a high cosine similarity; no model weights are needed.
class HashedNgramEmbedder : public TextEmbedder {
 public:
  explicit HashedNgramEmbedder(int dimension = 256);

  int dimension() const override { return dimension_; }
  std::string name() const override;
  absl::StatusOr<std::vector<std::vector<float>>> Embed(
      const std::vector<std::string>& texts) const override;

  // The embedding of one text.
  std::vector<float> EmbedOne(absl::string_view text) const;

 private:
  int dimension_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TEXT_HASHED_NGRAM_EMBEDDER_H_
