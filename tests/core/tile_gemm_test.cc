#include "common/core/tile_gemm.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "common/core/packed_weights.h"
#include "common/core/small_gemm.h"
#include "gtest/gtest.h"

namespace taaco::nn {
namespace {

TEST(Bfloat16Test, RoundsToNearestEvenAndKeepsNaN) {
  EXPECT_EQ(Bfloat16ToFloat(FloatToBfloat16(1.0f)), 1.0f);
  // 1 + 2^-8 lies halfway between 1 and 1 + 2^-7: ties go to even (1).
  EXPECT_EQ(Bfloat16ToFloat(FloatToBfloat16(1.0f + std::ldexp(1.0f, -8))),
            1.0f);
  EXPECT_EQ(Bfloat16ToFloat(FloatToBfloat16(1.0f + 3 * std::ldexp(1.0f, -8))),
            1.0f + std::ldexp(1.0f, -6));
  EXPECT_TRUE(std::isnan(Bfloat16ToFloat(FloatToBfloat16(std::nanf("")))));
  for (uint32_t bits = 0; bits < 0x10000u; ++bits) {
    const uint16_t value = static_cast<uint16_t>(bits);
    if ((value & 0x7f80u) == 0x7f80u && (value & 0x7fu) != 0) continue;  // NaN
    EXPECT_EQ(FloatToBfloat16(Bfloat16ToFloat(value)), value) << bits;
  }
}

TEST(Bfloat16Test, EveryHalfFloatIsASumOfTwo) {
  for (uint32_t bits = 0; bits < 0x10000u; ++bits) {
    const float half = HalfToFloat(static_cast<uint16_t>(bits));
    if (!std::isfinite(half)) continue;
    const uint16_t high = FloatToBfloat16(half);
    const uint16_t rest = FloatToBfloat16(half - Bfloat16ToFloat(high));
    EXPECT_EQ(Bfloat16ToFloat(high) + Bfloat16ToFloat(rest), half) << bits;
  }
}

Matrix<float> Random(int rows, int cols, Rng& rng) {
  std::uniform_real_distribution<float> dist(-1, 1);
  Matrix<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = dist(rng);
  return m;
}

// The half-rounded weight times x, in double, with each term's magnitude
// summed too (the scale an error is measured against).
void Reference(const Matrix<float>& x, const Matrix<float>& weight,
               const Matrix<float>& bias, Eigen::MatrixXd& value,
               Eigen::MatrixXd& magnitude) {
  value.resize(x.rows(), weight.rows());
  magnitude.resize(x.rows(), weight.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    for (Eigen::Index j = 0; j < weight.rows(); ++j) {
      double sum = bias(0, j), size = std::abs(bias(0, j));
      for (Eigen::Index p = 0; p < x.cols(); ++p) {
        const double term =
            double{x(i, p)} * HalfToFloat(FloatToHalf(weight(j, p)));
        sum += term;
        size += std::abs(term);
      }
      value(i, j) = sum;
      magnitude(i, j) = size;
    }
  }
}

// Row tiles of 16, depth tiles of 32, column tiles of 16, and their edges.
constexpr int kRows[] = {1, 2, 15, 16, 17, 40, 49};
constexpr int kDepths[] = {1, 24, 32, 33, 96, 128};
constexpr int kColumns[] = {4, 16, 17, 40, 96, 288};

struct Product {
  int n, k, m;
  Matrix<float> x, weight, bias;
};
// Every shape above with random inputs, weight and bias.
std::vector<Product> Products(uint64_t seed) {
  Rng rng(seed);
  std::vector<Product> products;
  for (int n : kRows) {
    for (int k : kDepths) {
      for (int m : kColumns) {
        products.push_back(
            {n, k, m, Random(n, k, rng), Random(m, k, rng), Random(1, m, rng)});
      }
    }
  }
  return products;
}

TEST(TileGemmTest, PortableSplitsGiveTheHalfFloatProduct) {
  for (const auto& [n, k, m, x, weight, bias] : Products(11)) {
    Eigen::MatrixXd expected, magnitude;
    Reference(x, weight, bias, expected, magnitude);
    Matrix<float> y(n, m);
    MultiplyTilesPortable(n, x.data(), k, TileWeights(weight), bias.data(),
                          y.data(), m);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) {
        // The inputs' rest parts keep ~16 significant bits.
        ASSERT_NEAR(y(i, j), expected(i, j), 3e-5 * magnitude(i, j))
            << n << "x" << k << "x" << m << " at " << i << "," << j;
      }
    }
  }
}

// On a CPU with AMX the matrix units must compute what the portable code
// does; elsewhere PackedWeights must not pick them, and then computes what
// MultiplyHalf does.
TEST(TileGemmTest, PackedWeightsUseTheMatrixUnitsExactlyWhereTheyWork) {
  for (const auto& [n, k, m, x, weight, bias] : Products(13)) {
    const PackedWeights packed(weight, PackedWeights::Use::kAllTokenRows);
    ASSERT_EQ(packed.on_tiles(), TileProductsAvailable());
    ASSERT_EQ(packed.in(), k);
    ASSERT_EQ(packed.out(), m);
    // Output rows wider than m: nothing may be written past column m.
    Matrix<float> fast = Matrix<float>::Constant(n, m + 3, 42.f);
    packed.Multiply(n, x.data(), k, bias.data(), fast.data(), m + 3);
    Matrix<float> expected(n, m);
    if (TileProductsAvailable()) {
      MultiplyTilesPortable(n, x.data(), k, TileWeights(weight), bias.data(),
                            expected.data(), m);
    } else {
      MultiplyHalf(n, x.data(), k, HalfWeights(weight), bias.data(),
                   expected.data(), m);
    }
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) {
        // Only the order of the float additions differs.
        ASSERT_NEAR(fast(i, j), expected(i, j), 2e-5 * (1 + k))
            << n << "x" << k << "x" << m << " at " << i << "," << j;
      }
      for (int j = m; j < m + 3; ++j) ASSERT_EQ(fast(i, j), 42.f);
    }
  }
  // One-row weights always stay in half floats.
  Rng rng(17);
  EXPECT_FALSE(
      PackedWeights(Random(8, 8, rng), PackedWeights::Use::kOneRow).on_tiles());
}

}  // namespace
}  // namespace taaco::nn
