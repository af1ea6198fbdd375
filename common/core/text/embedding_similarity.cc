#include "common/core/text/embedding_similarity.h"

#include <algorithm>

namespace taaco {

double EmbeddingSimilarity(const std::vector<float>& a,
                           const std::vector<float>& b) {
  double dot = 0;
  const size_t width = std::min(a.size(), b.size());
  for (size_t i = 0; i < width; ++i) dot += double{a[i]} * b[i];
  return dot;
}

}  // namespace taaco
