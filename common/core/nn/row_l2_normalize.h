#ifndef TAACO_COMMON_CORE_NN_ROW_L2_NORMALIZE_H_
#define TAACO_COMMON_CORE_NN_ROW_L2_NORMALIZE_H_

#include "common/core/nn/nn_tensor.h"

namespace taaco::nn {

// Rows shorter than this are divided by it instead of their length.
inline constexpr double kMinRowNorm = 1e-12;

// y_r = x_r / max(||x_r||, eps): the token parts are unit vectors so that
// type, concept and score weigh alike.
template <typename T>
void RowL2NormalizeForward(const Matrix<T>& x, Matrix<T>& y,
                           Eigen::Matrix<T, Eigen::Dynamic, 1>& norms);

// dx_r = (dy_r - y_r (y_r . dy_r)) / ||x_r||.
template <typename T>
void RowL2NormalizeBackward(const Matrix<T>& y,
                            const Eigen::Matrix<T, Eigen::Dynamic, 1>& norms,
                            const Matrix<T>& dy, Matrix<T>& dx);

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_ROW_L2_NORMALIZE_H_
