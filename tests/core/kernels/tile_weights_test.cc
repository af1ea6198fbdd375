#include "common/core/kernels/tile_weights.h"

#include <cmath>
#include <random>
#include <vector>

#include "common/core/kernels/cpu_features.h"
#include "common/core/kernels/half_float.h"
#include "common/core/kernels/kernels.h"
#include "common/core/kernels/tile_row_split.h"
#include "gtest/gtest.h"

namespace taaco::kernels {
namespace {

std::vector<float> Random(size_t size, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> dist(-1, 1);
  std::vector<float> values(size);
  for (float& v : values) v = dist(rng);
  return values;
}

// Row tiles of 16, depth tiles of 32, column tiles of 16, and their edges.
TEST(TileWeightsTest, ReferenceSplitsGiveTheHalfFloatProduct) {
  std::mt19937_64 rng(11);
  for (int n : {1, 2, 15, 16, 17, 40, 49}) {
    for (int k : {1, 24, 32, 33, 96, 128}) {
      for (int m : {4, 16, 17, 40, 96, 288}) {
        const std::vector<float> weight = Random(m * k, rng);
        const std::vector<float> x = Random(n * k, rng);
        const std::vector<float> bias = Random(m, rng);
        const TileWeights tiles(weight.data(), m, k,
                                PortableKernels().float_to_half);
        ASSERT_EQ(tiles.in(), k);
        ASSERT_EQ(tiles.out(), m);
        std::vector<float> y(n * m);
        MultiplyTilesReference(n, x.data(), k, tiles, bias.data(), y.data(), m);
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < m; ++j) {
            double sum = bias[j], size = std::abs(bias[j]);
            for (int p = 0; p < k; ++p) {
              const double term =
                  double{x[i * k + p]} * HalfToFloat(FloatToHalf(weight[j * k + p]));
              sum += term;
              size += std::abs(term);
            }
            // The inputs' rest parts keep ~16 significant bits.
            ASSERT_NEAR(y[i * m + j], sum, 3e-5 * size)
                << n << "x" << k << "x" << m << " at " << i << "," << j;
          }
        }
      }
    }
  }
}

#if defined(__x86_64__)
// The AMX kernel's row split ran on scratch whose alignment came from the
// build's compiler flags (16 bytes in a portable build) while its stores
// required 32: the first Predict on an AMX CPU faulted. The split needs
// only AVX-512 BF16, so it is checked wherever the CPU has that, on the
// kernel's own scratch, with rows of every parity and sizes that make the
// scratch grow (and land at any alignment).
TEST(TileWeightsTest, RowSplitOnTheKernelsScratchGivesEachRowsTwoParts) {
  if (!CpuFeatures::OfThisProcess().avx512bf16 ||
      !CpuFeatures::OfThisProcess().Supports(KernelLevel::kAvx512)) {
    GTEST_SKIP() << "this CPU has no AVX-512 BF16";
  }
  std::mt19937_64 rng(3);
  for (int n : {1, 17, 40, 400, 4000}) {
    for (int k : {24, 96, 100}) {
      const int ldx = k + 1;  // odd row stride: rows at every alignment
      const std::vector<float> x = Random(static_cast<size_t>(n) * ldx, rng);
      const size_t size = internal::TileRowSplitSize(n, k);
      const int width = internal::TileRowSplitWidth(k);
      ASSERT_EQ(size % width, 0u);
      std::vector<uint16_t> high(size), rest(size);
      internal::SplitRowsForTiles(n, k, x.data(), ldx, high.data(),
                                  rest.data());
      for (size_t r = 0; r < size / width; ++r) {
        for (int c = 0; c < width; ++c) {
          const size_t at = r * width + c;
          const float value =
              r < static_cast<size_t>(n) && c < k ? x[r * ldx + c] : 0.f;
          const uint16_t expected_high = FloatToBfloat16(value);
          ASSERT_EQ(high[at], expected_high) << n << "x" << k << " " << r;
          ASSERT_EQ(rest[at],
                    FloatToBfloat16(value - Bfloat16ToFloat(expected_high)));
        }
      }
    }
  }
}
#endif

}  // namespace
}  // namespace taaco::kernels
