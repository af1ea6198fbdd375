#ifndef TAACO_COMMON_CORE_NN_LAYER_NORM_H_
#define TAACO_COMMON_CORE_NN_LAYER_NORM_H_

#include <string>
#include <vector>

#include "common/core/nn/nn_tensor.h"

namespace taaco::nn {

// Added to the variance before its square root, as PyTorch's LayerNorm.
inline constexpr double kLayerNormEpsilon = 1e-5;

// Per-row layer normalization with learned gain and bias.
template <typename T>
class LayerNorm {
 public:
  // What Backward needs from Forward.
  struct Cache {
    Matrix<T> normalized;  // (x - mean) / std
    Eigen::Matrix<T, Eigen::Dynamic, 1> inv_std;
  };

  void Init(const std::string& name, int width);
  void Forward(const Matrix<T>& x, Matrix<T>& y, Cache& cache) const;
  void Backward(const Cache& cache, const Matrix<T>& dy, Matrix<T>& dx);
  void CollectParams(std::vector<Param<T>*>& out) {
    out.push_back(&gain_);
    out.push_back(&bias_);
  }
  const Param<T>& gain() const { return gain_; }
  const Param<T>& bias() const { return bias_; }

 private:
  Param<T> gain_;
  Param<T> bias_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_LAYER_NORM_H_
