#ifndef TAACO_COMMON_CORE_NN_MATRIX_PRODUCT_H_
#define TAACO_COMMON_CORE_NN_MATRIX_PRODUCT_H_

namespace taaco::nn {

// C = alpha op(A) op(B) + beta C on row-major blocks (leading dimensions
// lda, ldb, ldc), op(A) n x k and op(B) k x m; with beta == 0, C is only
// written. Training's products: float goes through the process's kernels
// (so a portable build trains as fast as the CPU allows), double through
// Eigen (the gradient checks' exact reference).
template <typename T>
void MatrixProduct(bool transpose_a, bool transpose_b, int n, int m, int k,
                   T alpha, const T* a, int lda, const T* b, int ldb, T beta,
                   T* c, int ldc);

// In place: softmax of each of `rows` rows of n entries, `stride` apart.
template <typename T>
void SoftmaxRows(int rows, int n, int stride, T* data);

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_MATRIX_PRODUCT_H_
