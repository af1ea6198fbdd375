// The kernels with AVX-512 (F, BW, DQ, VL): 16 floats a vector, half-float
// weights converted by the CPU as they are loaded. Everything after the
// target pragma is compiled for AVX-512 and runs only where the CPU
// features module found it; the headers above it are not.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "common/core/kernels/aligned_buffer.h"
#include "common/core/kernels/kernels.h"

#if defined(__x86_64__)
#include <immintrin.h>

#if defined(__clang__)
#pragma clang attribute push(                                         \
    __attribute__((                                                   \
        target("avx2,fma,f16c,avx512f,avx512bw,avx512dq,avx512vl"))), \
    apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2,fma,f16c,avx512f,avx512bw,avx512dq,avx512vl")
#endif

namespace taaco::kernels {
namespace {

inline __mmask16 FirstLanes(int count) {
  return count >= 16
             ? __mmask16(0xffff)
             : static_cast<__mmask16>((1u << (count > 0 ? count : 0)) - 1);
}

// Horizontal sum and maximum of 16 floats. Here and below, the masked
// forms of intrinsics with every lane set: GCC 12 warns about the unmasked
// ones' undefined pass-through operand.
inline __m256 LowHalf(__m512 v) {
  return _mm512_maskz_extractf32x8_ps(0xff, v, 0);
}
inline __m256 HighHalf(__m512 v) {
  return _mm512_maskz_extractf32x8_ps(0xff, v, 1);
}
inline float HorizontalSum(__m512 v) {
  const __m256 half = _mm256_add_ps(LowHalf(v), HighHalf(v));
  __m128 sum =
      _mm_add_ps(_mm256_castps256_ps128(half), _mm256_extractf128_ps(half, 1));
  sum = _mm_add_ps(sum, _mm_movehl_ps(sum, sum));
  sum = _mm_add_ss(sum, _mm_movehdup_ps(sum));
  return _mm_cvtss_f32(sum);
}
inline float HorizontalMax(__m512 v) {
  const __m256 half = _mm256_max_ps(LowHalf(v), HighHalf(v));
  __m128 max =
      _mm_max_ps(_mm256_castps256_ps128(half), _mm256_extractf128_ps(half, 1));
  max = _mm_max_ps(max, _mm_movehl_ps(max, max));
  max = _mm_max_ss(max, _mm_movehdup_ps(max));
  return _mm_cvtss_f32(max);
}

// 16 weights of a row as floats. Half rows are padded to whole vectors;
// float rows are read under `mask`.
inline __m512 LoadWeights(const uint16_t* row, __mmask16 /*mask*/) {
  return _mm512_maskz_cvtph_ps(
      0xffff, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row)));
}
inline __m512 LoadWeights(const float* row, __mmask16 mask) {
  return _mm512_maskz_loadu_ps(mask, row);
}

// How a block's accumulators start and end: from the bias and stored as
// they are (the model's products), or from zero and stored as
// alpha * acc + beta * C (the training GEMM).
struct Epilogue {
  const float* bias;  // kBias only; may be null
  float alpha, beta;
};

// One block of kRows rows x kVecs vectors of 16 columns: the accumulators
// stay in registers for the whole k loop. GCC 12 keeps them there only
// when the loops over rows and vectors are unrolled completely, hence the
// pragmas; without them it stores every accumulator to the stack on each
// step of k. x is read as x[r * ldx + p], or x[p * ldx + r] when
// kTransposedX.
template <int kRows, int kVecs, bool kTransposedX, bool kGemm, typename W>
inline void Block(int k, const float* x, int ldx, const W* w, int ldw,
                  const Epilogue& epilogue, __mmask16 last_mask, float* y,
                  int ldy) {
  __m512 acc[kRows][kVecs];
#pragma GCC unroll 4
  for (int v = 0; v < kVecs; ++v) {
    const __mmask16 mask = v + 1 == kVecs ? last_mask : __mmask16(0xffff);
    const __m512 init =
        !kGemm && epilogue.bias != nullptr
            ? _mm512_maskz_loadu_ps(mask, epilogue.bias + 16 * v)
            : _mm512_setzero_ps();
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) acc[r][v] = init;
  }
  for (int p = 0; p < k; ++p) {
    const W* wp = w + static_cast<size_t>(p) * ldw;
    __m512 weights[kVecs];
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      weights[v] = LoadWeights(wp + 16 * v,
                               v + 1 == kVecs ? last_mask : __mmask16(0xffff));
    }
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) {
      const __m512 a =
          _mm512_set1_ps(kTransposedX ? x[static_cast<size_t>(p) * ldx + r]
                                      : x[static_cast<size_t>(r) * ldx + p]);
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) {
        acc[r][v] = _mm512_fmadd_ps(a, weights[v], acc[r][v]);
      }
    }
  }
  const __m512 alpha = _mm512_set1_ps(epilogue.alpha);
  const __m512 beta = _mm512_set1_ps(epilogue.beta);
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      const __mmask16 mask = v + 1 == kVecs ? last_mask : __mmask16(0xffff);
      float* out = y + static_cast<size_t>(r) * ldy + 16 * v;
      __m512 value = acc[r][v];
      if (kGemm) {
        value = _mm512_mul_ps(alpha, value);
        if (epilogue.beta != 0) {
          value =
              _mm512_fmadd_ps(beta, _mm512_maskz_loadu_ps(mask, out), value);
        }
      }
      _mm512_mask_storeu_ps(out, mask, value);
    }
  }
}

template <int kRows, bool kTransposedX, bool kGemm, typename W>
inline void RowBlock(int vecs, int k, const float* x, int ldx, const W* w,
                     int ldw, const Epilogue& epilogue, __mmask16 last_mask,
                     float* y, int ldy) {
  switch (vecs) {
    case 1:
      return Block<kRows, 1, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                                  last_mask, y, ldy);
    case 2:
      return Block<kRows, 2, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                                  last_mask, y, ldy);
    case 3:
      return Block<kRows, 3, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                                  last_mask, y, ldy);
    default:
      return Block<kRows, 4, kTransposedX, kGemm>(k, x, ldx, w, ldw, epilogue,
                                                  last_mask, y, ldy);
  }
}

// Column panels of up to 64 (4 vectors); within a panel, rows four at a
// time, so a panel's weights are reused from L1 by every row block. The
// last rows go in one block too: each weight vector is then loaded and
// converted once for all of them.
template <bool kTransposedX, bool kGemm, typename W>
void Multiply(int n, int k, int m, const float* x, int ldx, const W* w, int ldw,
              Epilogue epilogue, float* y, int ldy) {
  // Row r of x starts at x + r * row_step.
  const size_t row_step = kTransposedX ? 1 : static_cast<size_t>(ldx);
  const float* bias = epilogue.bias;
  for (int j = 0; j < m; j += 64) {
    const int width = m - j < 64 ? m - j : 64;
    const int vecs = (width + 15) / 16;
    const __mmask16 last_mask = FirstLanes(width - 16 * (vecs - 1));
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
  for (int j = 0; j < count; j += 16) {
    const __mmask16 mask = FirstLanes(count - j);
    const __m512 values = _mm512_maskz_loadu_ps(mask, from + j);
    const __m256i halves = _mm512_maskz_cvtps_ph(
        0xffff, values, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    _mm256_mask_storeu_epi16(to + j, mask, halves);
  }
}

// e^x for x <= 0 (softmax after its shift), to about one float ulp:
// x = n ln2 + r with |r| <= ln2/2, e^r by its Taylor series to r^7, times
// 2^n through the exponent bits. Below -87 the result is 0.
inline __m512 ExpNonPositive(__m512 x) {
  const __m512 min_x = _mm512_set1_ps(-87.3f);
  const __mmask16 underflow = _mm512_cmp_ps_mask(x, min_x, _CMP_LT_OQ);
  x = _mm512_maskz_max_ps(0xffff, x, min_x);
  const __m512 n = _mm512_maskz_roundscale_ps(
      0xffff, _mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
      _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  // ln2 in two parts, so that n * ln2 is subtracted without rounding.
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693145751953125f), x);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(1.428606765330187045e-06f), r);
  __m512 p = _mm512_set1_ps(1.f / 5040);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 720));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 120));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 24));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 6));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f));
  const __m512i exponent = _mm512_maskz_slli_epi32(
      0xffff,
      _mm512_add_epi32(_mm512_maskz_cvtps_epi32(0xffff, n),
                       _mm512_set1_epi32(127)),
      23);
  return _mm512_maskz_mul_ps(static_cast<__mmask16>(~underflow), p,
                             _mm512_castsi512_ps(exponent));
}

// kRows rows side by side: one row is a chain of dependent steps (maximum,
// exps, sum, division) that leaves the core waiting; the rows' chains
// overlap.
template <int kRows>
inline void SoftmaxBlock(int n, int stride, float scale, float* data) {
  __m512 max[kRows];
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
    max[r] = _mm512_set1_ps(-__builtin_inff());
  }
  for (int j = 0; j < n; j += 16) {
    const __mmask16 mask = FirstLanes(n - j);
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) {
      max[r] = _mm512_mask_max_ps(
          max[r], mask, max[r],
          _mm512_maskz_loadu_ps(mask,
                                data + static_cast<size_t>(r) * stride + j));
    }
  }
  const __m512 factor = _mm512_set1_ps(scale);
  __m512 shift[kRows], sum[kRows];
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
    shift[r] = _mm512_set1_ps(HorizontalMax(max[r]));
    sum[r] = _mm512_setzero_ps();
  }
  for (int j = 0; j < n; j += 16) {
    const __mmask16 mask = FirstLanes(n - j);
#pragma GCC unroll 4
    for (int r = 0; r < kRows; ++r) {
      float* row = data + static_cast<size_t>(r) * stride + j;
      const __m512 x = _mm512_mul_ps(
          _mm512_sub_ps(_mm512_maskz_loadu_ps(mask, row), shift[r]), factor);
      const __m512 e = _mm512_maskz_mov_ps(mask, ExpNonPositive(x));
      _mm512_mask_storeu_ps(row, mask, e);
      sum[r] = _mm512_add_ps(sum[r], e);
    }
  }
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
    float* row = data + static_cast<size_t>(r) * stride;
    const __m512 inverse = _mm512_set1_ps(1.f / HorizontalSum(sum[r]));
    for (int j = 0; j < n; j += 16) {
      const __mmask16 mask = FirstLanes(n - j);
      _mm512_mask_storeu_ps(
          row + j, mask,
          _mm512_mul_ps(_mm512_maskz_loadu_ps(mask, row + j), inverse));
    }
  }
}

void SoftmaxRows(int rows, int n, int stride, float scale, float* data) {
  int r = 0;
  for (; r + 4 <= rows; r += 4) {
    SoftmaxBlock<4>(n, stride, scale, data + static_cast<size_t>(r) * stride);
  }
  for (; r < rows; ++r) {
    SoftmaxBlock<1>(n, stride, scale, data + static_cast<size_t>(r) * stride);
  }
}

void AddAndNormalize(int width, const float* a, const float* b,
                     const float* gain, const float* bias, float epsilon,
                     float* y) {
  __m512 sum = _mm512_setzero_ps();
  for (int j = 0; j < width; j += 16) {
    const __mmask16 mask = FirstLanes(width - j);
    const __m512 z = _mm512_add_ps(_mm512_maskz_loadu_ps(mask, a + j),
                                   _mm512_maskz_loadu_ps(mask, b + j));
    _mm512_mask_storeu_ps(y + j, mask, z);
    sum = _mm512_add_ps(sum, z);
  }
  const __m512 mean = _mm512_set1_ps(HorizontalSum(sum) / width);
  __m512 squares = _mm512_setzero_ps();
  for (int j = 0; j < width; j += 16) {
    const __mmask16 mask = FirstLanes(width - j);
    const __m512 centered =
        _mm512_maskz_sub_ps(mask, _mm512_maskz_loadu_ps(mask, y + j), mean);
    _mm512_mask_storeu_ps(y + j, mask, centered);
    squares = _mm512_fmadd_ps(centered, centered, squares);
  }
  const float inv_std =
      1.f / __builtin_sqrtf(HorizontalSum(squares) / width + epsilon);
  const __m512 scale = _mm512_set1_ps(inv_std);
  for (int j = 0; j < width; j += 16) {
    const __mmask16 mask = FirstLanes(width - j);
    const __m512 normalized =
        _mm512_mul_ps(_mm512_maskz_loadu_ps(mask, y + j), scale);
    _mm512_mask_storeu_ps(
        y + j, mask,
        _mm512_fmadd_ps(normalized, _mm512_maskz_loadu_ps(mask, gain + j),
                        _mm512_maskz_loadu_ps(mask, bias + j)));
  }
}

void Gemm(bool transpose_a, bool transpose_b, int n, int m, int k, float alpha,
          const float* a, int lda, const float* b, int ldb, float beta,
          float* c, int ldc) {
  // The block kernel reads op(B) along its rows: a transposed B is copied
  // into that order first (k x m, a small cost next to n * k * m).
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
const Kernels& Avx512Kernels() {
  static const Kernels kernels = [] {
    Kernels table;
    table.level = KernelLevel::kAvx512;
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
