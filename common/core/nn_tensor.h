#ifndef TAACO_COMMON_CORE_NN_TENSOR_H_
#define TAACO_COMMON_CORE_NN_TENSOR_H_

#include <random>
#include <string>
#include <vector>

#include "Eigen/Core"

namespace taaco::nn {

// Token-major matrices: one row per token. Row-major so that a sample's
// tokens are one contiguous block.
template <typename T>
using Matrix =
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using RowVector = Eigen::Matrix<T, 1, Eigen::Dynamic>;

using Rng = std::mt19937_64;

// A trainable tensor and its accumulated gradient.
template <typename T>
struct Param {
  std::string name;
  Matrix<T> value;
  Matrix<T> grad;

  void Resize(int rows, int cols) {
    value.setZero(rows, cols);
    grad.setZero(rows, cols);
  }
  void ZeroGrad() { grad.setZero(); }
  // Uniform in [-bound, bound].
  void InitUniform(T bound, Rng& rng) {
    std::uniform_real_distribution<double> dist(-double(bound), double(bound));
    for (Eigen::Index i = 0; i < value.size(); ++i) {
      value.data()[i] = static_cast<T>(dist(rng));
    }
  }
  void InitNormal(T stddev, Rng& rng) {
    std::normal_distribution<double> dist(0.0, double(stddev));
    for (Eigen::Index i = 0; i < value.size(); ++i) {
      value.data()[i] = static_cast<T>(dist(rng));
    }
  }
};

// Inverted dropout mask: entries are 0 or 1/(1-rate).
template <typename T>
Matrix<T> DropoutMask(int rows, int cols, double rate, Rng& rng) {
  Matrix<T> mask(rows, cols);
  const T keep_scale = static_cast<T>(1.0 / (1.0 - rate));
  std::bernoulli_distribution keep(1.0 - rate);
  for (Eigen::Index i = 0; i < mask.size(); ++i) {
    mask.data()[i] = keep(rng) ? keep_scale : T(0);
  }
  return mask;
}

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_TENSOR_H_
