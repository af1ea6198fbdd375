// Every kernel of every level this CPU supports against plain double
// arithmetic: products (weights as floats, half floats or tiles, with row
// strides, bias, and nothing written outside the output block), softmax,
// layer normalization and the training GEMM in all four transpositions.
#include "common/core/kernels/kernels.h"

#include <cmath>
#include <random>
#include <vector>

#include "common/core/kernels/half_float.h"
#include "common/core/kernels/packed_weights.h"
#include "gtest/gtest.h"

namespace taaco::kernels {
namespace {

constexpr float kUntouched = 42.f;

std::vector<float> Random(size_t size, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> dist(-1, 1);
  std::vector<float> values(size);
  for (float& v : values) v = dist(rng);
  return values;
}

class KernelsTest : public ::testing::TestWithParam<KernelLevel> {
 protected:
  const Kernels& kernels() const { return **KernelsFor(GetParam()); }
};

// y = bias + x w for a k x m w (row stride ldw), in double, and the sum
// of the terms' magnitudes (the scale an error is measured against).
void Reference(int n, int k, int m, const std::vector<float>& x, int ldx,
               const std::vector<float>& w, int ldw, const float* bias,
               std::vector<double>& value, std::vector<double>& magnitude) {
  value.assign(static_cast<size_t>(n) * m, 0);
  magnitude.assign(static_cast<size_t>(n) * m, 0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      double sum = bias != nullptr ? bias[j] : 0;
      double size = std::abs(sum);
      for (int p = 0; p < k; ++p) {
        const double term = double{x[i * ldx + p]} * w[p * ldw + j];
        sum += term;
        size += std::abs(term);
      }
      value[i * m + j] = sum;
      magnitude[i * m + j] = size;
    }
  }
}

// The shapes Predict and training use, and the edges of the 4-row blocks
// and of 8- and 16-column vectors.
TEST_P(KernelsTest, FloatProductsWithStridesAndBias) {
  std::mt19937_64 rng(9);
  for (int n : {1, 2, 3, 4, 5, 7, 17, 40}) {
    for (int k : {1, 24, 40, 96}) {
      for (int m : {1, 4, 8, 9, 24, 40, 70, 130}) {
        // Sub-blocks of wider matrices, as attention reads one head.
        const int ldx = k + 5, ldw = m + 7, ldy = m + 3;
        const std::vector<float> x = Random(n * ldx, rng);
        const std::vector<float> w = Random(k * ldw, rng);
        const std::vector<float> bias = Random(m, rng);
        for (const float* b :
             {static_cast<const float*>(nullptr), bias.data()}) {
          std::vector<double> expected, magnitude;
          Reference(n, k, m, x, ldx, w, ldw, b, expected, magnitude);
          std::vector<float> y(n * ldy, kUntouched);
          kernels().multiply_float(n, k, m, x.data(), ldx, w.data(), ldw, b,
                                   y.data(), ldy);
          for (int i = 0; i < n; ++i) {
            for (int j = 0; j < m; ++j) {
              ASSERT_NEAR(y[i * ldy + j], expected[i * m + j],
                          1e-6 * (1 + magnitude[i * m + j]))
                  << n << "x" << k << "x" << m << " at " << i << "," << j;
            }
            for (int j = m; j < ldy; ++j) ASSERT_EQ(y[i * ldy + j], kUntouched);
          }
        }
      }
    }
  }
}

TEST_P(KernelsTest, HalfProductsEqualTheProductOfTheRoundedWeights) {
  std::mt19937_64 rng(7);
  for (int n : {1, 2, 3, 4, 5, 6, 7, 17, 40}) {
    for (int k : {1, 24, 32, 96, 128}) {
      for (int m : {4, 16, 24, 40, 96, 128, 192, 288}) {
        const int ldw = (m + 15) / 16 * 16;  // padded rows, as packed
        const std::vector<float> x = Random(n * k, rng);
        std::vector<float> w = Random(k * ldw, rng);
        std::vector<uint16_t> halves(w.size());
        for (int p = 0; p < k; ++p) {
          for (int j = 0; j < ldw; ++j) {
            if (j >= m) w[p * ldw + j] = 0;
            halves[p * ldw + j] = FloatToHalf(w[p * ldw + j]);
            w[p * ldw + j] = HalfToFloat(halves[p * ldw + j]);
          }
        }
        const std::vector<float> bias = Random(m, rng);
        std::vector<double> expected, magnitude;
        Reference(n, k, m, x, k, w, ldw, bias.data(), expected, magnitude);
        const int ldy = m + 3;
        std::vector<float> y(n * ldy, kUntouched);
        kernels().multiply_half(n, k, m, x.data(), k, halves.data(), ldw,
                                bias.data(), y.data(), ldy);
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < m; ++j) {
            ASSERT_NEAR(y[i * ldy + j], expected[i * m + j],
                        1e-6 * (1 + magnitude[i * m + j]))
                << n << "x" << k << "x" << m << " at " << i << "," << j;
          }
          for (int j = m; j < ldy; ++j) ASSERT_EQ(y[i * ldy + j], kUntouched);
        }
      }
    }
  }
}

// PackedWeights picks the level's format for each use and multiplies as a
// Linear layer does (x weight^T + bias), with the weights rounded as that
// format rounds them; tiles keep about 16 bits of the inputs.
TEST_P(KernelsTest, PackedWeightsMultiplyInTheLevelsFormat) {
  std::mt19937_64 rng(13);
  for (PackedWeights::Use use :
       {PackedWeights::Use::kOneRow, PackedWeights::Use::kAllTokenRows}) {
    for (int n : {1, 3, 16, 17, 40, 49}) {
      for (int k : {1, 24, 33, 96, 128}) {
        for (int m : {4, 17, 96, 288}) {
          const std::vector<float> weight = Random(m * k, rng);  // out x in
          const std::vector<float> x = Random(n * k, rng);
          const std::vector<float> bias = Random(m, rng);
          const PackedWeights packed(weight.data(), m, k, use, kernels());
          const WeightFormat expected_format =
              use == PackedWeights::Use::kOneRow ? kernels().one_row_format
                                                 : kernels().token_rows_format;
          ASSERT_EQ(packed.format(), expected_format);
          ASSERT_EQ(packed.in(), k);
          ASSERT_EQ(packed.out(), m);
          std::vector<float> rounded(k * m);  // transposed: k x m
          for (int j = 0; j < m; ++j) {
            for (int p = 0; p < k; ++p) {
              const float value = weight[j * k + p];
              rounded[p * m + j] = packed.format() == WeightFormat::kFloat
                                       ? value
                                       : HalfToFloat(FloatToHalf(value));
            }
          }
          std::vector<double> expected, magnitude;
          Reference(n, k, m, x, k, rounded, m, bias.data(), expected,
                    magnitude);
          const double relative =
              packed.format() == WeightFormat::kTiles ? 3e-5 : 1e-6;
          const int ldy = m + 3;
          std::vector<float> y(n * ldy, kUntouched);
          packed.Multiply(n, x.data(), k, bias.data(), y.data(), ldy);
          for (int i = 0; i < n; ++i) {
            for (int j = 0; j < m; ++j) {
              ASSERT_NEAR(y[i * ldy + j], expected[i * m + j],
                          relative * (1 + magnitude[i * m + j]))
                  << n << "x" << k << "x" << m << " at " << i << "," << j;
            }
            for (int j = m; j < ldy; ++j) ASSERT_EQ(y[i * ldy + j], kUntouched);
          }
        }
      }
    }
  }
}

TEST_P(KernelsTest, SoftmaxRowsTouchOnlyTheirEntries) {
  std::mt19937_64 rng(21);
  for (int rows : {1, 3, 4, 5, 9}) {
    for (int n : {1, 2, 15, 16, 17, 40, 100}) {
      const int stride = n + 4;
      std::vector<float> data = Random(rows * stride, rng);
      for (float& v : data) v *= 30;  // exps far from 1
      for (int r = 0; r < rows; ++r) {
        for (int j = n; j < stride; ++j) data[r * stride + j] = kUntouched;
      }
      const float scale = 0.2f;
      std::vector<float> expected(data);
      for (int r = 0; r < rows; ++r) {
        double max = -1e300, sum = 0;
        for (int j = 0; j < n; ++j)
          max = std::max<double>(max, data[r * stride + j]);
        std::vector<double> e(n);
        for (int j = 0; j < n; ++j) {
          e[j] = std::exp((data[r * stride + j] - max) * scale);
          sum += e[j];
        }
        for (int j = 0; j < n; ++j) expected[r * stride + j] = e[j] / sum;
      }
      kernels().softmax_rows(rows, n, stride, scale, data.data());
      for (int i = 0; i < rows * stride; ++i) {
        ASSERT_NEAR(data[i], expected[i], 1e-6 * (1 + expected[i]))
            << rows << "x" << n << " at " << i;
      }
    }
  }
}

TEST_P(KernelsTest, AddAndNormalizeIsALayerNormOfTheSum) {
  std::mt19937_64 rng(23);
  for (int width : {1, 7, 8, 16, 17, 96, 100}) {
    const std::vector<float> a = Random(width, rng), b = Random(width, rng);
    const std::vector<float> gain = Random(width, rng),
                             bias = Random(width, rng);
    const float epsilon = 1e-5f;
    double mean = 0, variance = 0;
    for (int j = 0; j < width; ++j) mean += double{a[j]} + b[j];
    mean /= width;
    for (int j = 0; j < width; ++j) {
      variance += std::pow(double{a[j]} + b[j] - mean, 2);
    }
    variance /= width;
    std::vector<float> y(width + 1, kUntouched);
    kernels().add_and_normalize(width, a.data(), b.data(), gain.data(),
                                bias.data(), epsilon, y.data());
    std::vector<float> in_place(a);  // y may be one of the summands
    kernels().add_and_normalize(width, in_place.data(), b.data(), gain.data(),
                                bias.data(), epsilon, in_place.data());
    for (int j = 0; j < width; ++j) {
      const double expected = (double{a[j]} + b[j] - mean) /
                                  std::sqrt(variance + epsilon) * gain[j] +
                              bias[j];
      ASSERT_NEAR(y[j], expected, 1e-5) << width << " at " << j;
      ASSERT_EQ(in_place[j], y[j]);
    }
    ASSERT_EQ(y[width], kUntouched);
  }
}

TEST_P(KernelsTest, GemmInEveryTranspositionWithAlphaAndBeta) {
  std::mt19937_64 rng(29);
  struct Shape {
    int n, m, k;
  };
  // Linear layers, their gradients (k = rows of a batch) and attention.
  for (const Shape& shape :
       {Shape{1, 1, 1}, Shape{5, 3, 7}, Shape{40, 40, 24}, Shape{40, 24, 40},
        Shape{96, 96, 640}, Shape{640, 128, 96}, Shape{17, 70, 33}}) {
    const auto [n, m, k] = shape;
    for (bool transpose_a : {false, true}) {
      for (bool transpose_b : {false, true}) {
        for (float beta : {0.f, 1.f, 0.5f}) {
          const float alpha = 0.7f;
          // Stored shapes, with spare columns: A is n x k (or k x n), B is
          // k x m (or m x k).
          const int a_rows = transpose_a ? k : n, a_cols = transpose_a ? n : k;
          const int b_rows = transpose_b ? m : k, b_cols = transpose_b ? k : m;
          const int lda = a_cols + 3, ldb = b_cols + 2, ldc = m + 5;
          const std::vector<float> a = Random(a_rows * lda, rng);
          const std::vector<float> b = Random(b_rows * ldb, rng);
          std::vector<float> c = Random(n * ldc, rng);
          for (int i = 0; i < n; ++i) {
            for (int j = m; j < ldc; ++j) c[i * ldc + j] = kUntouched;
          }
          if (beta == 0) {  // C is only written: garbage must not leak in
            for (int i = 0; i < n; ++i) {
              for (int j = 0; j < m; ++j) c[i * ldc + j] = std::nanf("");
            }
          }
          const std::vector<float> before(c);
          kernels().gemm(transpose_a, transpose_b, n, m, k, alpha, a.data(),
                         lda, b.data(), ldb, beta, c.data(), ldc);
          for (int i = 0; i < n; ++i) {
            for (int j = 0; j < m; ++j) {
              double sum = 0, size = 0;
              for (int p = 0; p < k; ++p) {
                const double term =
                    double{transpose_a ? a[p * lda + i] : a[i * lda + p]} *
                    (transpose_b ? b[j * ldb + p] : b[p * ldb + j]);
                sum += term;
                size += std::abs(term);
              }
              const double expected =
                  alpha * sum + (beta == 0 ? 0 : beta * before[i * ldc + j]);
              ASSERT_NEAR(c[i * ldc + j], expected, 1e-6 * (1 + size))
                  << n << "x" << m << "x" << k << " ta=" << transpose_a
                  << " tb=" << transpose_b << " beta=" << beta << " at " << i
                  << "," << j;
            }
            for (int j = m; j < ldc; ++j) ASSERT_EQ(c[i * ldc + j], kUntouched);
          }
        }
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(SupportedLevels, KernelsTest,
                         ::testing::ValuesIn(SupportedKernelLevels()),
                         [](const ::testing::TestParamInfo<KernelLevel>& info) {
                           return std::string(KernelLevelName(info.param));
                         });

}  // namespace
}  // namespace taaco::kernels
