#ifndef TAACO_COMMON_CORE_NN_MULTI_HEAD_ATTENTION_H_
#define TAACO_COMMON_CORE_NN_MULTI_HEAD_ATTENTION_H_

#include <string>
#include <vector>

#include "common/core/nn/linear.h"
#include "common/core/nn/nn_tensor.h"
#include "common/core/nn/sequence_layout.h"

namespace taaco::nn {

// Scaled dot-product self-attention with several heads, each sample
// attending only within its own valid tokens.
template <typename T>
class MultiHeadAttention {
 public:
  struct Cache {
    Matrix<T> q, k, v;  // projections (q only for query rows)
    Matrix<T> context;  // attention-weighted values, heads concatenated
    // attention[s * heads + h]: (queries of s) x (valid keys of s).
    std::vector<Matrix<T>> attention;
  };

  void Init(const std::string& name, int width, int heads, Rng& rng);

  // x: every row of the batch; xq: the query rows (x itself for kAll, the
  // <OUT> rows for kOutOnly). y: one output row per query row.
  void Forward(const Matrix<T>& x, const Matrix<T>& xq,
               const SequenceLayout& layout, QueryRows query_rows, Matrix<T>& y,
               Cache& cache) const;

  // `attention_grad`, if given (kOutOnly only), holds per sample a
  // heads x length gradient of the loss w.r.t. the <OUT> query's attention
  // probabilities, from the explanation loss. Writes dx (through keys and
  // values) and dxq (through queries).
  void Backward(const Matrix<T>& x, const Matrix<T>& xq,
                const SequenceLayout& layout, QueryRows query_rows,
                const Cache& cache, const Matrix<T>& dy,
                const std::vector<Matrix<T>>* attention_grad, Matrix<T>& dx,
                Matrix<T>& dxq);

  int heads() const { return heads_; }
  const Linear<T>& query() const { return query_; }
  const Linear<T>& key() const { return key_; }
  const Linear<T>& value() const { return value_; }
  const Linear<T>& output() const { return output_; }
  void CollectParams(std::vector<Param<T>*>& out);

 private:
  // First query row and number of query rows of sample s.
  static std::pair<int, int> QueryBlock(const SequenceLayout& layout,
                                        QueryRows query_rows, int s);

  int width_ = 0;
  int heads_ = 1;
  Linear<T> query_;
  Linear<T> key_;
  Linear<T> value_;
  Linear<T> output_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_MULTI_HEAD_ATTENTION_H_
