#ifndef TAACO_COMMON_CORE_SMALL_GEMM_H_
#define TAACO_COMMON_CORE_SMALL_GEMM_H_

#include <cstdint>
#include <vector>

#include "common/core/nn_tensor.h"
#include "common/util/huge_page_arena.h"

namespace taaco::nn {

// A Linear layer's weight, transposed (in x out, row-major) and stored as
// IEEE half floats, for Predict: a serving model's weights are read from
// memory once per prediction (there are too many models to stay in cache),
// so halving their bytes shortens the matrix products that dominate it.
// Rows are padded with zero columns to a multiple of 16. The storage comes
// from the HugePageArena.
class HalfWeights {
 public:
  HalfWeights() = default;
  // From a (out x in) weight as Linear holds it.
  explicit HalfWeights(const Matrix<float>& weight);

  int in() const { return in_; }
  int out() const { return out_; }
  int stride() const { return stride_; }
  const uint16_t* data() const { return data_.data(); }

 private:
  int in_ = 0;
  int out_ = 0;
  int stride_ = 0;
  HugePageArray<uint16_t> data_;
};

uint16_t FloatToHalf(float value);
float HalfToFloat(uint16_t half);

// y[i][j] = bias[j] + sum_p x[i][p] * w[p][j] for i < n, j < w.out(), with
// row strides ldx and ldy; bias may be null. No allocation: Predict calls
// these on small matrices, where packing and allocating (as a general GEMM
// does) would cost as much as the arithmetic.
void MultiplyHalf(int n, const float* x, int ldx, const HalfWeights& w,
                  const float* bias, float* y, int ldy);

// y = x w for a float w (k x m, row stride ldw), e.g. attention's keys.
void MultiplyFloat(int n, int k, int m, const float* x, int ldx, const float* w,
                   int ldw, float* y, int ldy);

// The same products in plain C++: the fallback for CPUs without AVX-512,
// and the reference the tests compare the vector versions with.
void MultiplyHalfPortable(int n, const float* x, int ldx, const HalfWeights& w,
                          const float* bias, float* y, int ldy);
void MultiplyFloatPortable(int n, int k, int m, const float* x, int ldx,
                           const float* w, int ldw, float* y, int ldy);

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_SMALL_GEMM_H_
