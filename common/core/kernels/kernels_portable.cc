// The kernels in plain C++, for any CPU: what the vector levels are held to
// in the tests, and the fallback where they cannot run. Weights are stored
// as floats at this level (a CPU without F16C would convert half floats in
// software), so no product converts or allocates anything.
#include <cmath>
#include <cstring>

#include "common/core/kernels/aligned_buffer.h"
#include "common/core/kernels/half_float.h"
#include "common/core/kernels/kernels.h"

namespace taaco::kernels {
namespace {

void FloatToHalfRow(const float* from, uint16_t* to, int count) {
  for (int i = 0; i < count; ++i) to[i] = FloatToHalf(from[i]);
}

void InitRow(int m, const float* bias, float* y) {
  if (bias != nullptr) {
    std::memcpy(y, bias, sizeof(float) * m);
  } else {
    std::memset(y, 0, sizeof(float) * m);
  }
}

void MultiplyFloat(int n, int k, int m, const float* x, int ldx,
                   const float* w, int ldw, const float* bias, float* y,
                   int ldy) {
  for (int i = 0; i < n; ++i) {
    float* out = y + static_cast<size_t>(i) * ldy;
    InitRow(m, bias, out);
    for (int p = 0; p < k; ++p) {
      const float a = x[static_cast<size_t>(i) * ldx + p];
      const float* wp = w + static_cast<size_t>(p) * ldw;
      for (int j = 0; j < m; ++j) out[j] += a * wp[j];
    }
  }
}

// Each weight is converted once per call, a panel of columns at a time,
// then used for every row.
void MultiplyHalf(int n, int k, int m, const float* x, int ldx,
                  const uint16_t* w, int ldw, const float* bias, float* y,
                  int ldy) {
  constexpr int kPanel = 256;
  float converted[kPanel];
  for (int i = 0; i < n; ++i) {
    InitRow(m, bias, y + static_cast<size_t>(i) * ldy);
  }
  for (int j0 = 0; j0 < m; j0 += kPanel) {
    const int width = m - j0 < kPanel ? m - j0 : kPanel;
    for (int p = 0; p < k; ++p) {
      const uint16_t* wp = w + static_cast<size_t>(p) * ldw + j0;
      for (int j = 0; j < width; ++j) converted[j] = HalfToFloat(wp[j]);
      for (int i = 0; i < n; ++i) {
        const float a = x[static_cast<size_t>(i) * ldx + p];
        float* out = y + static_cast<size_t>(i) * ldy + j0;
        for (int j = 0; j < width; ++j) out[j] += a * converted[j];
      }
    }
  }
}

void SoftmaxRows(int rows, int n, int stride, float scale, float* data) {
  for (int r = 0; r < rows; ++r) {
    float* row = data + static_cast<size_t>(r) * stride;
    float max = row[0];
    for (int j = 1; j < n; ++j) max = row[j] > max ? row[j] : max;
    float sum = 0;
    for (int j = 0; j < n; ++j) {
      row[j] = std::exp((row[j] - max) * scale);
      sum += row[j];
    }
    const float inverse = 1.f / sum;
    for (int j = 0; j < n; ++j) row[j] *= inverse;
  }
}

void AddAndNormalize(int width, const float* a, const float* b,
                     const float* gain, const float* bias, float epsilon,
                     float* y) {
  float sum = 0;
  for (int j = 0; j < width; ++j) {
    y[j] = a[j] + b[j];
    sum += y[j];
  }
  const float mean = sum / width;
  float squares = 0;
  for (int j = 0; j < width; ++j) {
    y[j] -= mean;
    squares += y[j] * y[j];
  }
  const float inv_std = 1.f / std::sqrt(squares / width + epsilon);
  for (int j = 0; j < width; ++j) y[j] = y[j] * inv_std * gain[j] + bias[j];
}

void Gemm(bool transpose_a, bool transpose_b, int n, int m, int k, float alpha,
          const float* a, int lda, const float* b, int ldb, float beta,
          float* c, int ldc) {
  // op(B) row-major, so that the innermost loop runs along a row of it.
  thread_local AlignedBuffer<float> packed;
  const float* rows_of_b = b;
  int ldr = ldb;
  if (transpose_b) {
    float* to = packed.Fit(static_cast<size_t>(k) * m);
    for (int j = 0; j < m; ++j) {
      for (int p = 0; p < k; ++p) {
        to[static_cast<size_t>(p) * m + j] = b[static_cast<size_t>(j) * ldb + p];
      }
    }
    rows_of_b = to;
    ldr = m;
  }
  for (int i = 0; i < n; ++i) {
    float* out = c + static_cast<size_t>(i) * ldc;
    if (beta == 0) {
      std::memset(out, 0, sizeof(float) * m);
    } else if (beta != 1) {
      for (int j = 0; j < m; ++j) out[j] *= beta;
    }
    for (int p = 0; p < k; ++p) {
      const float scaled =
          alpha * (transpose_a ? a[static_cast<size_t>(p) * lda + i]
                               : a[static_cast<size_t>(i) * lda + p]);
      const float* bp = rows_of_b + static_cast<size_t>(p) * ldr;
      for (int j = 0; j < m; ++j) out[j] += scaled * bp[j];
    }
  }
  packed.ShrinkTo(kKeptScratchFloats);
}

}  // namespace

const Kernels& PortableKernels() {
  static const Kernels kernels = [] {
    Kernels table;
    table.level = KernelLevel::kPortable;
    table.one_row_format = WeightFormat::kFloat;
    table.token_rows_format = WeightFormat::kFloat;
    table.float_to_half = FloatToHalfRow;
    table.multiply_float = MultiplyFloat;
    table.multiply_half = MultiplyHalf;
    table.softmax_rows = SoftmaxRows;
    table.add_and_normalize = AddAndNormalize;
    table.gemm = Gemm;
    return table;
  }();
  return kernels;
}

}  // namespace taaco::kernels
