#include "common/core/kernels/cpu_features.h"

#include <cstdlib>
#include <string>

#include "common/core/kernels/kernels.h"
#include "gtest/gtest.h"

namespace taaco::kernels {
namespace {

TEST(CpuFeaturesTest, LevelNamesRoundTripAndUnknownNamesAreRefused) {
  for (KernelLevel level : kAllKernelLevels) {
    EXPECT_EQ(*ParseKernelLevel(KernelLevelName(level)), level);
  }
  const absl::StatusOr<KernelLevel> unknown = ParseKernelLevel("avx1024");
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("avx1024"), std::string::npos);
}

// Supported levels form a prefix of the list: each needs what the one
// before needs. Portable is always there.
TEST(CpuFeaturesTest, SupportedLevelsArePortableAndThenEachLevelInTurn) {
  const std::vector<KernelLevel> supported = SupportedKernelLevels();
  ASSERT_FALSE(supported.empty());
  for (size_t i = 0; i < supported.size(); ++i) {
    EXPECT_EQ(supported[i], kAllKernelLevels[i]);
  }
  const CpuFeatures& cpu = CpuFeatures::OfThisProcess();
  for (KernelLevel level : kAllKernelLevels) {
    const bool listed = static_cast<size_t>(level) < supported.size();
    EXPECT_EQ(cpu.Supports(level), listed) << KernelLevelName(level);
    EXPECT_EQ(cpu.MissingFor(level).empty(), listed);
    const absl::StatusOr<const Kernels*> kernels = KernelsFor(level);
    if (listed) {
      ASSERT_TRUE(kernels.ok());
      EXPECT_EQ((*kernels)->level, level);
    } else {
      EXPECT_EQ(kernels.status().code(), absl::StatusCode::kFailedPrecondition);
      EXPECT_NE(kernels.status().message().find(cpu.MissingFor(level)),
                std::string::npos);
    }
  }
}

// Only the AMX level stores tiles; only the portable one stores floats
// (it has no half-float conversion instructions to count on).
TEST(CpuFeaturesTest, EachLevelPacksWeightsInItsOwnFormat) {
  for (KernelLevel level : SupportedKernelLevels()) {
    const Kernels& kernels = **KernelsFor(level);
    const bool amx = level == KernelLevel::kAmx;
    EXPECT_EQ(kernels.token_rows_format == WeightFormat::kTiles, amx);
    EXPECT_EQ(kernels.multiply_tiles != nullptr, amx);
    EXPECT_NE(kernels.one_row_format, WeightFormat::kTiles);
    EXPECT_EQ(kernels.one_row_format == WeightFormat::kFloat,
              level == KernelLevel::kPortable);
  }
}

// The process's choice: what TAACO_KERNELS names (the suite runs once per
// supported level with it set), else the fastest supported.
TEST(CpuFeaturesTest, TheActiveLevelIsTheForcedOneOrTheFastest) {
  const char* forced = std::getenv(kKernelLevelVariable);
  const KernelLevel expected = forced != nullptr && *forced != '\0'
                                   ? *ParseKernelLevel(forced)
                                   : SupportedKernelLevels().back();
  EXPECT_EQ(*InitKernels(), expected);
  EXPECT_EQ(ActiveKernels().level, expected);
  EXPECT_EQ(
      DescribeKernelChoice().rfind(std::string(KernelLevelName(expected)), 0),
      0u)
      << DescribeKernelChoice();
}

}  // namespace
}  // namespace taaco::kernels
