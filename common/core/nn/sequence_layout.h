#ifndef TAACO_COMMON_CORE_NN_SEQUENCE_LAYOUT_H_
#define TAACO_COMMON_CORE_NN_SEQUENCE_LAYOUT_H_

#include <vector>

namespace taaco::nn {

// Where each sample's tokens sit in a batch matrix. Samples are contiguous
// row blocks; a block may end in padding rows beyond `lengths[s]`, which
// attention never reads as keys. Row offsets[s] is the sample's <OUT> token.
struct SequenceLayout {
  std::vector<int> offsets;
  std::vector<int> lengths;
  int num_rows = 0;

  int num_samples() const { return static_cast<int>(offsets.size()); }
  // Rows of sample s including its padding.
  int Span(int s) const {
    return (s + 1 < num_samples() ? offsets[s + 1] : num_rows) - offsets[s];
  }
};

// Which rows of a layer act as queries: all of them, or only each sample's
// <OUT> row (enough for the last layer, whose other outputs nobody reads).
enum class QueryRows { kAll, kOutOnly };

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_SEQUENCE_LAYOUT_H_
