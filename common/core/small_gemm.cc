#include "common/core/small_gemm.h"

#include <algorithm>
#include <cstring>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace taaco::nn {

uint16_t FloatToHalf(float value) {
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  const uint32_t sign = (bits >> 16) & 0x8000u;
  const int32_t exponent = static_cast<int32_t>((bits >> 23) & 0xff) - 127;
  uint32_t mantissa = bits & 0x7fffffu;
  if (exponent == 128) {  // inf or nan
    return static_cast<uint16_t>(sign | 0x7c00u | (mantissa ? 0x200u : 0u));
  }
  if (exponent > 15) return static_cast<uint16_t>(sign | 0x7c00u);
  if (exponent >= -14) {
    // Normal: round the 23-bit mantissa to 10 bits, to nearest even.
    uint32_t half =
        sign | (static_cast<uint32_t>(exponent + 15) << 10) | (mantissa >> 13);
    const uint32_t rest = mantissa & 0x1fffu;
    if (rest > 0x1000u || (rest == 0x1000u && (half & 1u))) ++half;
    return static_cast<uint16_t>(half);
  }
  if (exponent < -25) return static_cast<uint16_t>(sign);
  // Subnormal half.
  mantissa |= 0x800000u;
  const int shift = -exponent - 1;  // 14..24
  uint32_t half = sign | (mantissa >> shift);
  const uint32_t rest = mantissa & ((1u << shift) - 1);
  const uint32_t halfway = 1u << (shift - 1);
  if (rest > halfway || (rest == halfway && (half & 1u))) ++half;
  return static_cast<uint16_t>(half);
}

float HalfToFloat(uint16_t half) {
  const uint32_t sign = (half & 0x8000u) << 16;
  const uint32_t exponent = (half >> 10) & 0x1fu;
  uint32_t mantissa = half & 0x3ffu;
  uint32_t bits;
  if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | (mantissa << 13);
  } else if (exponent != 0) {
    bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
  } else if (mantissa == 0) {
    bits = sign;
  } else {
    int shift = 0;
    while ((mantissa & 0x400u) == 0) {
      mantissa <<= 1;
      ++shift;
    }
    bits = sign | (static_cast<uint32_t>(113 - shift) << 23) |
           ((mantissa & 0x3ffu) << 13);
  }
  float value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

HalfWeights::HalfWeights(const Matrix<float>& weight)
    : in_(static_cast<int>(weight.cols())),
      out_(static_cast<int>(weight.rows())),
      stride_((out_ + 15) / 16 * 16),
      data_(static_cast<size_t>(in_) * stride_) {
  // Every model load packs all its weights, so the conversion runs 16 at a
  // time where the CPU converts (rounding to nearest even, as FloatToHalf;
  // the tests check the two agree). Padding columns convert zeros.
  const Matrix<float> transposed = weight.transpose();
  for (int p = 0; p < in_; ++p) {
    const float* from = transposed.row(p).data();
    uint16_t* to = data_.data() + static_cast<size_t>(p) * stride_;
#if defined(__AVX512F__)
    for (int j = 0; j < out_; j += 16) {
      const int count = std::min(16, out_ - j);
      const __m512 values = _mm512_maskz_loadu_ps(
          static_cast<__mmask16>((1u << count) - 1), from + j);
      _mm256_storeu_si256(
          reinterpret_cast<__m256i*>(to + j),
          _mm512_maskz_cvtps_ph(0xffff, values,
                                _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
    }
#else
    for (int j = 0; j < out_; ++j) to[j] = FloatToHalf(from[j]);
#endif
  }
}

void MultiplyHalfPortable(int n, const float* x, int ldx, const HalfWeights& w,
                          const float* bias, float* y, int ldy) {
  const int k = w.in();
  const int m = w.out();
  std::vector<float> row(m);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) row[j] = bias != nullptr ? bias[j] : 0.f;
    for (int p = 0; p < k; ++p) {
      const float a = x[i * ldx + p];
      const uint16_t* wp = w.data() + static_cast<size_t>(p) * w.stride();
      for (int j = 0; j < m; ++j) row[j] += a * HalfToFloat(wp[j]);
    }
    std::copy(row.begin(), row.end(), y + i * ldy);
  }
}

void MultiplyFloatPortable(int n, int k, int m, const float* x, int ldx,
                           const float* w, int ldw, float* y, int ldy) {
  for (int i = 0; i < n; ++i) {
    float* out = y + i * ldy;
    std::fill(out, out + m, 0.f);
    for (int p = 0; p < k; ++p) {
      const float a = x[i * ldx + p];
      const float* wp = w + p * ldw;
      for (int j = 0; j < m; ++j) out[j] += a * wp[j];
    }
  }
}

#if defined(__AVX512F__)
namespace {

// Loads 16 weights of row p starting at column j as floats. Half rows are
// padded to whole vectors; float rows are read under `mask`.
inline __m512 LoadWeights(const uint16_t* row, __mmask16 /*mask*/) {
  // The masked form with every lane: GCC 12 warns about the unmasked one.
  return _mm512_maskz_cvtph_ps(
      0xffff, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row)));
}
inline __m512 LoadWeights(const float* row, __mmask16 mask) {
  return _mm512_maskz_loadu_ps(mask, row);
}

// One block of kRows rows x kVecs vectors of 16 columns: the accumulators
// stay in registers for the whole k loop. GCC 12 keeps them there only when
// the loops over rows and vectors are unrolled completely, hence the
// pragmas; without them it stored every accumulator to the stack on each
// step of k (a third of the attention products' samples in perf).
template <int kRows, int kVecs, typename W>
inline void Block(int k, const float* x, int ldx, const W* w, int ldw,
                  const float* bias, __mmask16 last_mask, float* y, int ldy) {
  __m512 acc[kRows][kVecs];
#pragma GCC unroll 4
  for (int v = 0; v < kVecs; ++v) {
    const __mmask16 mask = v + 1 == kVecs ? last_mask : __mmask16(0xffff);
    const __m512 init = bias != nullptr
                            ? _mm512_maskz_loadu_ps(mask, bias + 16 * v)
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
      const __m512 a = _mm512_set1_ps(x[r * ldx + p]);
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) {
        acc[r][v] = _mm512_fmadd_ps(a, weights[v], acc[r][v]);
      }
    }
  }
#pragma GCC unroll 4
  for (int r = 0; r < kRows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      const __mmask16 mask = v + 1 == kVecs ? last_mask : __mmask16(0xffff);
      _mm512_mask_storeu_ps(y + r * ldy + 16 * v, mask, acc[r][v]);
    }
  }
}

template <int kRows, typename W>
inline void RowBlock(int vecs, int k, const float* x, int ldx, const W* w,
                     int ldw, const float* bias, __mmask16 last_mask, float* y,
                     int ldy) {
  switch (vecs) {
    case 1:
      return Block<kRows, 1>(k, x, ldx, w, ldw, bias, last_mask, y, ldy);
    case 2:
      return Block<kRows, 2>(k, x, ldx, w, ldw, bias, last_mask, y, ldy);
    case 3:
      return Block<kRows, 3>(k, x, ldx, w, ldw, bias, last_mask, y, ldy);
    default:
      return Block<kRows, 4>(k, x, ldx, w, ldw, bias, last_mask, y, ldy);
  }
}

// Column panels of up to 64 (4 vectors); within a panel, rows four at a
// time, so a panel's weights are reused from L1 by every row block.
template <typename W>
void Multiply(int n, int k, int m, const float* x, int ldx, const W* w, int ldw,
              const float* bias, float* y, int ldy) {
  for (int j = 0; j < m; j += 64) {
    const int width = std::min(64, m - j);
    const int vecs = (width + 15) / 16;
    const int tail = width - 16 * (vecs - 1);
    const __mmask16 last_mask = static_cast<__mmask16>((1u << tail) - 1);
    const float* panel_bias = bias != nullptr ? bias + j : nullptr;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
      RowBlock<4>(vecs, k, x + i * ldx, ldx, w + j, ldw, panel_bias, last_mask,
                  y + i * ldy + j, ldy);
    }
    // The last rows in one block too: each weight vector is then loaded and
    // converted once for all of them.
    switch (n - i) {
      case 3:
        RowBlock<3>(vecs, k, x + i * ldx, ldx, w + j, ldw, panel_bias,
                    last_mask, y + i * ldy + j, ldy);
        break;
      case 2:
        RowBlock<2>(vecs, k, x + i * ldx, ldx, w + j, ldw, panel_bias,
                    last_mask, y + i * ldy + j, ldy);
        break;
      case 1:
        RowBlock<1>(vecs, k, x + i * ldx, ldx, w + j, ldw, panel_bias,
                    last_mask, y + i * ldy + j, ldy);
        break;
    }
  }
}

}  // namespace
#endif

void MultiplyHalf(int n, const float* x, int ldx, const HalfWeights& w,
                  const float* bias, float* y, int ldy) {
#if defined(__AVX512F__)
  Multiply(n, w.in(), w.out(), x, ldx, w.data(), w.stride(), bias, y, ldy);
#else
  MultiplyHalfPortable(n, x, ldx, w, bias, y, ldy);
#endif
}

void MultiplyFloat(int n, int k, int m, const float* x, int ldx, const float* w,
                   int ldw, float* y, int ldy) {
#if defined(__AVX512F__)
  Multiply<float>(n, k, m, x, ldx, w, ldw, nullptr, y, ldy);
#else
  MultiplyFloatPortable(n, k, m, x, ldx, w, ldw, y, ldy);
#endif
}

}  // namespace taaco::nn
