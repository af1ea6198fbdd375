// The kernels with AVX2, FMA and F16C: 8 floats a vector, half-float
// weights converted by the CPU as they are loaded. Everything inside the
// target pragma is compiled for these instructions and runs only where the
// CPU features module found them; the headers above it are not.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "common/core/kernels/aligned_buffer.h"
#include "common/core/kernels/kernels.h"

#if defined(__x86_64__)
#include <immintrin.h>

#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2,fma,f16c"))), \
                             apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2,fma,f16c")
#endif

namespace taaco::kernels {
namespace {

// Lanes below `count` set (all bits), the others clear.
inline __m256i FirstLanes(int count) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(count),
                            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

inline float HorizontalSum(__m256 v) {
  __m128 sum =
      _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  sum = _mm_add_ps(sum, _mm_movehl_ps(sum, sum));
  sum = _mm_add_ss(sum, _mm_movehdup_ps(sum));
  return _mm_cvtss_f32(sum);
}

inline float HorizontalMax(__m256 v) {
  __m128 max =
      _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  max = _mm_max_ps(max, _mm_movehl_ps(max, max));
  max = _mm_max_ss(max, _mm_movehdup_ps(max));
  return _mm_cvtss_f32(max);
}

// 8 weights of a row as floats. Half rows are padded to whole vectors of
// 16; float rows are read under `mask`.
inline __m256 LoadWeights(const uint16_t* row, __m256i /*mask*/) {
  return _mm256_cvtph_ps(
      _mm_loadu_si128(reinterpret_cast<const __m128i*>(row)));
}
inline __m256 LoadWeights(const float* row, __m256i mask) {
  return _mm256_maskload_ps(row, mask);
}

struct Epilogue {
  const float* bias;  // the model's products only; may be null
  float alpha, beta;  // the training GEMM only
};

// kRows rows x kVecs vectors of 8 columns, accumulated in registers (the
// 16 vector registers hold 4 x 2 accumulators, the weights and the
// broadcast row value). x is read as x[r * ldx + p], or x[p * ldx + r]
// when kTransposedX.
template <int kRows, int kVecs, bool kTransposedX, bool kGemm, typename W>
inline void Block(int k, const float* x, int ldx, const W* w, int ldw,
                  const Epilogue& epilogue, __m256i last_mask, float* y,
                  int ldy) {
  const __m256i all = _mm256_set1_epi32(-1);
  __m256 acc[kRows][kVecs];
#pragma GCC unroll 4
  for (int v = 0; v < kVecs; ++v) {
    const __m256i mask = v + 1 == kVecs ? last_mask : all;
    const __m256 init = !kGemm && epilogue.bias != nullptr
                            ? _mm256_maskload_ps(epilogue.bias + 8 * v, mask)
                            : _mm256_setzero_ps();
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) acc[r][v] = init;
  }
  for (int p = 0; p < k; ++p) {
    const W* wp = w + static_cast<size_t>(p) * ldw;
    __m256 weights[kVecs];
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      weights[v] = LoadWeights(wp + 8 * v, v + 1 == kVecs ? last_mask : all);
    }
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) {
      const __m256 a = _mm256_broadcast_ss(
          kTransposedX ? &x[static_cast<size_t>(p) * ldx + r]
                       : &x[static_cast<size_t>(r) * ldx + p]);
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) {
        acc[r][v] = _mm256_fmadd_ps(a, weights[v], acc[r][v]);
      }
    }
  }
  const __m256 alpha = _mm256_set1_ps(epilogue.alpha);
  const __m256 beta = _mm256_set1_ps(epilogue.beta);
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      const __m256i mask = v + 1 == kVecs ? last_mask : all;
      float* out = y + static_cast<size_t>(r) * ldy + 8 * v;
      __m256 value = acc[r][v];
      if (kGemm) {
        value = _mm256_mul_ps(alpha, value);
        if (epilogue.beta != 0) {
          value = _mm256_fmadd_ps(beta, _mm256_maskload_ps(out, mask), value);
        }
      }
      _mm256_maskstore_ps(out, mask, value);
    }
  }
}

template <int kRows, bool kTransposedX, bool kGemm, typename W>
inline void RowBlock(int vecs, int k, const float* x, int ldx, const W* w,
                     int ldw, const Epilogue& epilogue, __m256i last_mask,
                     float* y, int ldy) {
  if (vecs == 1) {
    return Block<kRows, 1, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                                last_mask, y, ldy);
  }
  return Block<kRows, 2, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                              last_mask, y, ldy);
}

// Column panels of 16; within a panel, rows four at a time.
template <bool kTransposedX, bool kGemm, typename W>
void Multiply(int n, int k, int m, const float* x, int ldx, const W* w, int ldw,
              Epilogue epilogue, float* y, int ldy) {
  const size_t row_step = kTransposedX ? 1 : static_cast<size_t>(ldx);
  const float* bias = epilogue.bias;
  for (int j = 0; j < m; j += 16) {
    const int width = m - j < 16 ? m - j : 16;
    const int vecs = (width + 7) / 8;
    const __m256i last_mask = FirstLanes(width - 8 * (vecs - 1));
    Epilogue panel = epilogue;
    panel.bias = bias != nullptr ? bias + j : nullptr;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
      RowBlock<4, kTransposedX, kGemm>(
          vecs, k, x + i * row_step, ldx, w + j, ldw, panel, last_mask,
          y + static_cast<size_t>(i) * ldy + j, ldy);
    }
    float* rest = y + static_cast<size_t>(i) * ldy + j;
    switch (n - i) {
      case 3:
        RowBlock<3, kTransposedX, kGemm>(vecs, k, x + i * row_step, ldx, w + j,
                                         ldw, panel, last_mask, rest, ldy);
        break;
      case 2:
        RowBlock<2, kTransposedX, kGemm>(vecs, k, x + i * row_step, ldx, w + j,
                                         ldw, panel, last_mask, rest, ldy);
        break;
      case 1:
        RowBlock<1, kTransposedX, kGemm>(vecs, k, x + i * row_step, ldx, w + j,
                                         ldw, panel, last_mask, rest, ldy);
        break;
    }
  }
}

void MultiplyFloatWeights(int n, int k, int m, const float* x, int ldx,
                          const float* w, int ldw, const float* bias, float* y,
                          int ldy) {
  Multiply<false, false>(n, k, m, x, ldx, w, ldw, {bias, 1.f, 0.f}, y, ldy);
}

void MultiplyHalfWeights(int n, int k, int m, const float* x, int ldx,
                         const uint16_t* w, int ldw, const float* bias,
                         float* y, int ldy) {
  Multiply<false, false>(n, k, m, x, ldx, w, ldw, {bias, 1.f, 0.f}, y, ldy);
}

void FloatToHalfRow(const float* from, uint16_t* to, int count) {
  int j = 0;
  for (; j + 8 <= count; j += 8) {
    _mm_storeu_si128(
        reinterpret_cast<__m128i*>(to + j),
        _mm256_cvtps_ph(_mm256_loadu_ps(from + j), _MM_FROUND_TO_NEAREST_INT));
  }
  if (j < count) {
    alignas(32) uint16_t halves[8];
    _mm_store_si128(
        reinterpret_cast<__m128i*>(halves),
        _mm256_cvtps_ph(_mm256_maskload_ps(from + j, FirstLanes(count - j)),
                        _MM_FROUND_TO_NEAREST_INT));
    std::memcpy(to + j, halves, sizeof(uint16_t) * (count - j));
  }
}

// e^x for x <= 0, as in the AVX-512 kernels: x = n ln2 + r, e^r by its
// Taylor series to r^7, times 2^n through the exponent bits; 0 below -87.
inline __m256 ExpNonPositive(__m256 x) {
  const __m256 min_x = _mm256_set1_ps(-87.3f);
  const __m256 in_range = _mm256_cmp_ps(x, min_x, _CMP_GE_OQ);
  x = _mm256_max_ps(x, min_x);
  const __m256 n =
      _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                      _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693145751953125f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(1.428606765330187045e-06f), r);
  __m256 p = _mm256_set1_ps(1.f / 5040);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 720));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 120));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 24));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 6));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(0.5f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  const __m256i exponent = _mm256_slli_epi32(
      _mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_and_ps(in_range,
                       _mm256_mul_ps(p, _mm256_castsi256_ps(exponent)));
}

void SoftmaxRows(int rows, int n, int stride, float scale, float* data) {
  const __m256 factor = _mm256_set1_ps(scale);
  for (int r = 0; r < rows; ++r) {
    float* row = data + static_cast<size_t>(r) * stride;
    __m256 max = _mm256_set1_ps(-__builtin_inff());
    for (int j = 0; j < n; j += 8) {
      const __m256i mask = FirstLanes(n - j);
      max = _mm256_blendv_ps(
          max, _mm256_max_ps(max, _mm256_maskload_ps(row + j, mask)),
          _mm256_castsi256_ps(mask));
    }
    const __m256 shift = _mm256_set1_ps(HorizontalMax(max));
    __m256 sum = _mm256_setzero_ps();
    for (int j = 0; j < n; j += 8) {
      const __m256i mask = FirstLanes(n - j);
      const __m256 x = _mm256_mul_ps(
          _mm256_sub_ps(_mm256_maskload_ps(row + j, mask), shift), factor);
      const __m256 e =
          _mm256_and_ps(_mm256_castsi256_ps(mask), ExpNonPositive(x));
      _mm256_maskstore_ps(row + j, mask, e);
      sum = _mm256_add_ps(sum, e);
    }
    const __m256 inverse = _mm256_set1_ps(1.f / HorizontalSum(sum));
    for (int j = 0; j < n; j += 8) {
      const __m256i mask = FirstLanes(n - j);
      _mm256_maskstore_ps(
          row + j, mask,
          _mm256_mul_ps(_mm256_maskload_ps(row + j, mask), inverse));
    }
  }
}

void AddAndNormalize(int width, const float* a, const float* b,
                     const float* gain, const float* bias, float epsilon,
                     float* y) {
  __m256 sum = _mm256_setzero_ps();
  for (int j = 0; j < width; j += 8) {
    const __m256i mask = FirstLanes(width - j);
    const __m256 z = _mm256_add_ps(_mm256_maskload_ps(a + j, mask),
                                   _mm256_maskload_ps(b + j, mask));
    _mm256_maskstore_ps(y + j, mask, z);
    sum = _mm256_add_ps(sum, z);
  }
  const __m256 mean = _mm256_set1_ps(HorizontalSum(sum) / width);
  __m256 squares = _mm256_setzero_ps();
  for (int j = 0; j < width; j += 8) {
    const __m256i mask = FirstLanes(width - j);
    const __m256 centered =
        _mm256_and_ps(_mm256_castsi256_ps(mask),
                      _mm256_sub_ps(_mm256_maskload_ps(y + j, mask), mean));
    _mm256_maskstore_ps(y + j, mask, centered);
    squares = _mm256_fmadd_ps(centered, centered, squares);
  }
  const __m256 scale = _mm256_set1_ps(
      1.f / __builtin_sqrtf(HorizontalSum(squares) / width + epsilon));
  for (int j = 0; j < width; j += 8) {
    const __m256i mask = FirstLanes(width - j);
    const __m256 normalized =
        _mm256_mul_ps(_mm256_maskload_ps(y + j, mask), scale);
    _mm256_maskstore_ps(
        y + j, mask,
        _mm256_fmadd_ps(normalized, _mm256_maskload_ps(gain + j, mask),
                        _mm256_maskload_ps(bias + j, mask)));
  }
}

void Gemm(bool transpose_a, bool transpose_b, int n, int m, int k, float alpha,
          const float* a, int lda, const float* b, int ldb, float beta,
          float* c, int ldc) {
  // As in the AVX-512 kernels: a transposed B is copied into row order.
  thread_local AlignedBuffer<float> packed;
  const float* rows_of_b = b;
  int ldr = ldb;
  if (transpose_b) {
    float* to = packed.Fit(static_cast<size_t>(k) * m);
    for (int j = 0; j < m; ++j) {
      const float* from = b + static_cast<size_t>(j) * ldb;
      for (int p = 0; p < k; ++p) to[static_cast<size_t>(p) * m + j] = from[p];
    }
    rows_of_b = to;
    ldr = m;
  }
  const Epilogue epilogue{nullptr, alpha, beta};
  if (transpose_a) {
    Multiply<true, true>(n, k, m, a, lda, rows_of_b, ldr, epilogue, c, ldc);
  } else {
    Multiply<false, true>(n, k, m, a, lda, rows_of_b, ldr, epilogue, c, ldc);
  }
  packed.ShrinkTo(kKeptScratchFloats);
}

}  // namespace
}  // namespace taaco::kernels

#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif

namespace taaco::kernels {

// Outside the target region: building the table must run on any CPU.
const Kernels& Avx2Kernels() {
  static const Kernels kernels = [] {
    Kernels table;
    table.level = KernelLevel::kAvx2;
    table.one_row_format = WeightFormat::kHalf;
    table.token_rows_format = WeightFormat::kHalf;
    table.float_to_half = FloatToHalfRow;
    table.multiply_float = MultiplyFloatWeights;
    table.multiply_half = MultiplyHalfWeights;
    table.softmax_rows = SoftmaxRows;
    table.add_and_normalize = AddAndNormalize;
    table.gemm = Gemm;
    return table;
  }();
  return kernels;
}

}  // namespace taaco::kernels

#endif  // defined(__x86_64__)
