#include "common/core/nn/matrix_product.h"

#include "Eigen/Core"
#include "common/core/kernels/kernels.h"

namespace taaco::nn {

template <>
void MatrixProduct<float>(bool transpose_a, bool transpose_b, int n, int m,
                          int k, float alpha, const float* a, int lda,
                          const float* b, int ldb, float beta, float* c,
                          int ldc) {
  if (n == 0 || m == 0) return;
  kernels::ActiveKernels().gemm(transpose_a, transpose_b, n, m, k, alpha, a,
                                lda, b, ldb, beta, c, ldc);
}

template <>
void MatrixProduct<double>(bool transpose_a, bool transpose_b, int n, int m,
                           int k, double alpha, const double* a, int lda,
                           const double* b, int ldb, double beta, double* c,
                           int ldc) {
  if (n == 0 || m == 0) return;
  using RowMajor =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using ColMajor = Eigen::MatrixXd;
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<RowMajor, 0, Stride> out(c, n, m, Stride(ldc));
  // A row-major block read transposed is a column-major one.
  auto product = [&](const auto& left) {
    if (transpose_b) {
      Eigen::Map<const ColMajor, 0, Stride> right(b, k, m, Stride(ldb));
      return RowMajor(alpha * left * right);
    }
    Eigen::Map<const RowMajor, 0, Stride> right(b, k, m, Stride(ldb));
    return RowMajor(alpha * left * right);
  };
  RowMajor result =
      transpose_a
          ? product(Eigen::Map<const ColMajor, 0, Stride>(a, n, k, Stride(lda)))
          : product(
                Eigen::Map<const RowMajor, 0, Stride>(a, n, k, Stride(lda)));
  if (beta == 0) {
    out = result;
  } else {
    out = beta * out + result;
  }
}

template <>
void SoftmaxRows<float>(int rows, int n, int stride, float* data) {
  if (rows == 0 || n == 0) return;
  kernels::ActiveKernels().softmax_rows(rows, n, stride, 1.f, data);
}

template <>
void SoftmaxRows<double>(int rows, int n, int stride, double* data) {
  for (int r = 0; r < rows; ++r) {
    Eigen::Map<Eigen::ArrayXd> row(data + static_cast<size_t>(r) * stride, n);
    row = (row - row.maxCoeff()).exp();
    row /= row.sum();
  }
}

}  // namespace taaco::nn
