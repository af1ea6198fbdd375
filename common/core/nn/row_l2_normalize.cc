#include "common/core/nn/row_l2_normalize.h"

#include <algorithm>

namespace taaco::nn {
template <typename T>
void RowL2NormalizeForward(const Matrix<T>& x, Matrix<T>& y,
                           Eigen::Matrix<T, Eigen::Dynamic, 1>& norms) {
  norms = x.rowwise().norm().cwiseMax(T(kMinRowNorm));
  y = x.array().colwise() / norms.array();
}

template <typename T>
void RowL2NormalizeBackward(const Matrix<T>& y,
                            const Eigen::Matrix<T, Eigen::Dynamic, 1>& norms,
                            const Matrix<T>& dy, Matrix<T>& dx) {
  const Eigen::Matrix<T, Eigen::Dynamic, 1> dots =
      (y.array() * dy.array()).rowwise().sum();
  dx = ((dy.array() - y.array().colwise() * dots.array()).colwise() /
        norms.array())
           .matrix();
}

template void RowL2NormalizeForward<float>(const Matrix<float>&, Matrix<float>&,
                                           Eigen::Matrix<float, -1, 1>&);
template void RowL2NormalizeForward<double>(const Matrix<double>&,
                                            Matrix<double>&,
                                            Eigen::Matrix<double, -1, 1>&);
template void RowL2NormalizeBackward<float>(const Matrix<float>&,
                                            const Eigen::Matrix<float, -1, 1>&,
                                            const Matrix<float>&,
                                            Matrix<float>&);
template void RowL2NormalizeBackward<double>(
    const Matrix<double>&, const Eigen::Matrix<double, -1, 1>&,
    const Matrix<double>&, Matrix<double>&);

}  // namespace taaco::nn
