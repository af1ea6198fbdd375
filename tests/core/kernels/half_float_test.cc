#include "common/core/kernels/half_float.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "common/core/kernels/kernels.h"
#include "gtest/gtest.h"

namespace taaco::kernels {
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

// Every level's vector conversion (what packing uses) gives the bits the
// scalar one gives, subnormals, overflow and row tails included.
TEST(HalfConversionTest, EveryLevelConvertsAsTheScalarCode) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> exponent(-30, 17);
  std::vector<float> values;
  for (int i = 0; i < 200000; ++i) {
    values.push_back(std::ldexp(1.0f + (rng() % 100000) / 1e5f,
                                static_cast<int>(exponent(rng))) *
                     (i % 2 ? 1 : -1));
  }
  values.push_back(std::numeric_limits<float>::infinity());
  values.push_back(65520.f);  // rounds up to infinity
  values.push_back(0.f);
  for (KernelLevel level : SupportedKernelLevels()) {
    const Kernels& kernels = **KernelsFor(level);
    for (int count : {1, 7, 15, 16, 17, 31, static_cast<int>(values.size())}) {
      std::vector<uint16_t> halves(count + 1, 0xabcd);
      kernels.float_to_half(values.data(), halves.data(), count);
      for (int i = 0; i < count; ++i) {
        ASSERT_EQ(halves[i], FloatToHalf(values[i]))
            << KernelLevelName(level) << " " << values[i];
      }
      ASSERT_EQ(halves[count], 0xabcd) << "wrote past the row";
    }
  }
}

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

}  // namespace
}  // namespace taaco::kernels
