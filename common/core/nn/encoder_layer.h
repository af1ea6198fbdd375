#ifndef TAACO_COMMON_CORE_NN_ENCODER_LAYER_H_
#define TAACO_COMMON_CORE_NN_ENCODER_LAYER_H_

#include <string>
#include <vector>

#include "common/core/nn/layer_norm.h"
#include "common/core/nn/linear.h"
#include "common/core/nn/multi_head_attention.h"
#include "common/core/nn/nn_tensor.h"
#include "common/core/nn/sequence_layout.h"

namespace taaco::nn {

// A post-norm transformer encoder layer, as PyTorch's default
// TransformerEncoderLayer (ReLU feed-forward):
//   x1 = LN1(x + Dropout(SelfAttention(x)))
//   y  = LN2(x1 + Dropout(W2 Dropout(ReLU(W1 x1))))
template <typename T>
class EncoderLayer {
 public:
  struct Cache {
    Matrix<T> xq;  // the query rows of the input
    typename MultiHeadAttention<T>::Cache attention;
    Matrix<T> attention_out;                                  // after dropout
    Matrix<T> dropout_attention, dropout_hidden, dropout_ff;  // masks
    typename LayerNorm<T>::Cache norm1, norm2;
    Matrix<T> x1;
    Matrix<T> hidden_pre;  // W1 x1 + b1
    Matrix<T> hidden;      // after ReLU and dropout
    Matrix<T> ff_out;      // after dropout
    bool training = false;
  };

  void Init(const std::string& name, int width, int heads, int ff_width,
            Rng& rng);

  // y has one row per query row. `rng` is used only when dropout > 0.
  void Forward(const Matrix<T>& x, const SequenceLayout& layout,
               QueryRows query_rows, double dropout, Rng* rng, Matrix<T>& y,
               Cache& cache) const;

  // dx receives the gradient w.r.t. every row of x.
  void Backward(const Matrix<T>& x, const SequenceLayout& layout,
                QueryRows query_rows, const Cache& cache, const Matrix<T>& dy,
                const std::vector<Matrix<T>>* attention_grad, Matrix<T>& dx);

  const MultiHeadAttention<T>& attention() const { return attention_; }
  const LayerNorm<T>& norm1() const { return norm1_; }
  const LayerNorm<T>& norm2() const { return norm2_; }
  const Linear<T>& ff1() const { return ff1_; }
  const Linear<T>& ff2() const { return ff2_; }
  int ff_width() const { return ff1_.out(); }
  void CollectParams(std::vector<Param<T>*>& out);

 private:
  MultiHeadAttention<T> attention_;
  LayerNorm<T> norm1_;
  LayerNorm<T> norm2_;
  Linear<T> ff1_;
  Linear<T> ff2_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_ENCODER_LAYER_H_
