#include "common/core/nn/layer_norm.h"

#include <cmath>

namespace taaco::nn {

template <typename T>
void LayerNorm<T>::Init(const std::string& name, int width) {
  gain_.name = name + ".weight";
  bias_.name = name + ".bias";
  gain_.Resize(1, width);
  gain_.value.setOnes();
  bias_.Resize(1, width);
}

template <typename T>
void LayerNorm<T>::Forward(const Matrix<T>& x, Matrix<T>& y,
                           Cache& cache) const {
  const Eigen::Index rows = x.rows();
  const T width = static_cast<T>(x.cols());
  cache.normalized.resize(rows, x.cols());
  cache.inv_std.resize(rows);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const T mean = x.row(r).sum() / width;
    auto centered = x.row(r).array() - mean;
    const T variance = centered.square().sum() / width;
    const T inv_std = T(1) / std::sqrt(variance + T(kLayerNormEpsilon));
    cache.inv_std(r) = inv_std;
    cache.normalized.row(r) = centered * inv_std;
  }
  y = (cache.normalized.array().rowwise() * gain_.value.row(0).array())
          .rowwise() +
      bias_.value.row(0).array();
}

template <typename T>
void LayerNorm<T>::Backward(const Cache& cache, const Matrix<T>& dy,
                            Matrix<T>& dx) {
  gain_.grad.row(0) +=
      (dy.array() * cache.normalized.array()).colwise().sum().matrix();
  bias_.grad.row(0) += dy.colwise().sum();
  const T width = static_cast<T>(dy.cols());
  dx.resize(dy.rows(), dy.cols());
  for (Eigen::Index r = 0; r < dy.rows(); ++r) {
    const auto dnorm = (dy.row(r).array() * gain_.value.row(0).array()).eval();
    const T mean_d = dnorm.sum() / width;
    const T mean_dx = (dnorm * cache.normalized.row(r).array()).sum() / width;
    dx.row(r) = (cache.inv_std(r) *
                 (dnorm - mean_d - cache.normalized.row(r).array() * mean_dx))
                    .matrix();
  }
}

template class LayerNorm<float>;
template class LayerNorm<double>;

}  // namespace taaco::nn
