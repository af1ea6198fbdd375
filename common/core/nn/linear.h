#ifndef TAACO_COMMON_CORE_NN_LINEAR_H_
#define TAACO_COMMON_CORE_NN_LINEAR_H_

#include <string>
#include <vector>

#include "common/core/nn/nn_tensor.h"

namespace taaco::nn {

// y = x W^T + b, with W of shape (out, in) as in PyTorch.
template <typename T>
class Linear {
 public:
  void Init(const std::string& name, int in, int out, Rng& rng);
  // Xavier-uniform weights and zero bias, as PyTorch initializes attention
  // projections.
  void InitXavier(const std::string& name, int in, int out, Rng& rng);

  void Forward(const Matrix<T>& x, Matrix<T>& y) const;
  // Accumulates weight and bias gradients; writes dx if non-null.
  void Backward(const Matrix<T>& x, const Matrix<T>& dy, Matrix<T>* dx);

  int in() const { return static_cast<int>(weight_.value.cols()); }
  int out() const { return static_cast<int>(weight_.value.rows()); }
  void CollectParams(std::vector<Param<T>*>& out) {
    out.push_back(&weight_);
    out.push_back(&bias_);
  }
  Param<T>& weight() { return weight_; }
  Param<T>& bias() { return bias_; }
  const Param<T>& weight() const { return weight_; }
  const Param<T>& bias() const { return bias_; }

 private:
  Param<T> weight_;
  Param<T> bias_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_LINEAR_H_
