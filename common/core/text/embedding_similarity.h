#ifndef TAACO_COMMON_CORE_TEXT_EMBEDDING_SIMILARITY_H_
#define TAACO_COMMON_CORE_TEXT_EMBEDDING_SIMILARITY_H_

#include <vector>

namespace taaco {

// Cosine similarity of two TextEmbedder vectors: their dot product, since
// embedders return unit vectors (accumulated in double). Over the shorter
// length if the widths differ.
double EmbeddingSimilarity(const std::vector<float>& a,
                           const std::vector<float>& b);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TEXT_EMBEDDING_SIMILARITY_H_
