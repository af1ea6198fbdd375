#include "common/core/small_gemm.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "gtest/gtest.h"

#if defined(__F16C__)
#include <immintrin.h>
#endif

namespace taaco::nn {
namespace {

TEST(HalfConversionTest, EveryFiniteHalfSurvivesARoundTrip) {
  for (uint32_t bits = 0; bits < 0x10000u; ++bits) {
    const uint16_t half = static_cast<uint16_t>(bits);
    if ((half & 0x7c00u) == 0x7c00u && (half & 0x3ffu) != 0) continue;  // NaN
    EXPECT_EQ(FloatToHalf(HalfToFloat(half)), half) << std::hex << bits;
  }
}

TEST(HalfConversionTest, RoundsToNearestEvenAndSaturatesToInfinity) {
  EXPECT_EQ(HalfToFloat(FloatToHalf(1.0f)), 1.0f);
  // 1 + 2^-11 lies halfway between 1 and 1 + 2^-10: ties go to even (1).
  EXPECT_EQ(HalfToFloat(FloatToHalf(1.0f + std::ldexp(1.0f, -11))), 1.0f);
  EXPECT_EQ(HalfToFloat(FloatToHalf(1.0f + 3 * std::ldexp(1.0f, -11))),
            1.0f + std::ldexp(1.0f, -9));
  EXPECT_EQ(HalfToFloat(FloatToHalf(1e6f)),
            std::numeric_limits<float>::infinity());
  EXPECT_EQ(HalfToFloat(FloatToHalf(-1e-9f)), -0.0f);
  EXPECT_TRUE(std::isnan(HalfToFloat(FloatToHalf(std::nanf("")))));
  // Smallest subnormal half.
  EXPECT_EQ(HalfToFloat(FloatToHalf(std::ldexp(1.0f, -24))),
            std::ldexp(1.0f, -24));
}

#if defined(__F16C__)
TEST(HalfConversionTest, AgreesWithTheHardwareConversion) {
  Rng rng(5);
  std::uniform_real_distribution<float> exponent(-30, 17);
  for (int i = 0; i < 200000; ++i) {
    const float value = std::ldexp(1.0f + (rng() % 100000) / 1e5f,
                                   static_cast<int>(exponent(rng))) *
                        (i % 2 ? 1 : -1);
    EXPECT_EQ(FloatToHalf(value), _cvtss_sh(value, 0)) << value;
  }
}
#endif

Matrix<float> Random(int rows, int cols, Rng& rng) {
  std::uniform_real_distribution<float> dist(-1, 1);
  Matrix<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = dist(rng);
  return m;
}

// Every shape Predict uses, and the edges of the 4-row and 16-column blocks.
TEST(SmallGemmTest, HalfProductsEqualTheFloatProductOfTheRoundedWeights) {
  Rng rng(7);
  for (int n : {1, 2, 3, 4, 5, 6, 7, 17, 40}) {
    for (int k : {1, 24, 32, 96, 128}) {
      for (int m : {4, 16, 24, 40, 96, 128, 192, 288}) {
        const Matrix<float> x = Random(n, k, rng);
        const Matrix<float> weight = Random(m, k, rng);
        const Matrix<float> bias = Random(1, m, rng);
        const HalfWeights packed(weight);
        Matrix<float> rounded(m, k);
        for (Eigen::Index i = 0; i < weight.size(); ++i) {
          rounded.data()[i] = HalfToFloat(FloatToHalf(weight.data()[i]));
        }
        Matrix<float> expected = x * rounded.transpose();
        expected.rowwise() += bias.row(0);
        // Output rows wider than m: nothing may be written past column m.
        Matrix<float> fast = Matrix<float>::Constant(n, m + 3, 42.f);
        Matrix<float> portable(n, m);
        MultiplyHalf(n, x.data(), k, packed, bias.data(), fast.data(), m + 3);
        MultiplyHalfPortable(n, x.data(), k, packed, bias.data(),
                             portable.data(), m);
        const float tolerance = 1e-5f * k;
        EXPECT_LE((fast.leftCols(m) - expected).cwiseAbs().maxCoeff(),
                  tolerance)
            << n << "x" << k << "x" << m;
        EXPECT_LE((portable - expected).cwiseAbs().maxCoeff(), tolerance);
        EXPECT_TRUE((fast.rightCols(3).array() == 42.f).all());
      }
    }
  }
}

TEST(SmallGemmTest, FloatProductsMatchEigenWithStrides) {
  Rng rng(9);
  for (int n : {1, 2, 3, 4, 6, 7, 40}) {
    for (int k : {1, 24, 40}) {
      for (int m : {1, 24, 40, 70}) {
        // Sub-blocks of wider matrices, as attention reads one head.
        const Matrix<float> x = Random(n, k + 5, rng);
        const Matrix<float> w = Random(k, m + 7, rng);
        const Matrix<float> expected = x.leftCols(k) * w.leftCols(m);
        Matrix<float> fast = Matrix<float>::Constant(n, m + 2, 42.f);
        Matrix<float> portable(n, m);
        MultiplyFloat(n, k, m, x.data(), k + 5, w.data(), m + 7, fast.data(),
                      m + 2);
        MultiplyFloatPortable(n, k, m, x.data(), k + 5, w.data(), m + 7,
                              portable.data(), m);
        EXPECT_LE((fast.leftCols(m) - expected).cwiseAbs().maxCoeff(),
                  1e-5f * k);
        EXPECT_LE((portable - expected).cwiseAbs().maxCoeff(), 1e-5f * k);
        EXPECT_TRUE((fast.rightCols(2).array() == 42.f).all());
      }
    }
  }
}

}  // namespace
}  // namespace taaco::nn
