#include "common/core/kernels/tile_weights.h"

#include <vector>

#include "common/core/kernels/half_float.h"

namespace taaco::kernels {
namespace {

void Split(float value, uint16_t& high, uint16_t& rest) {
  high = FloatToBfloat16(value);
  rest = FloatToBfloat16(value - Bfloat16ToFloat(high));
}

}  // namespace

TileWeights::TileWeights(const float* weight, int out, int in,
                         void (*to_half)(const float*, uint16_t*, int))
    : in_(in),
      out_(out),
      data_(static_cast<size_t>(column_tiles()) * depth_tiles() *
            kTileElements) {
  std::vector<uint16_t> row(in);
  for (int column = 0; column < out_; ++column) {
    to_half(weight + static_cast<size_t>(column) * in, row.data(), in);
    for (int input = 0; input < in_; ++input) {
      data_.data()[BlockOffset(column / kColumns, input / kDepth) +
                   OffsetInBlock(column, input)] = row[input];
    }
  }
}

void MultiplyTilesReference(int n, const float* x, int ldx,
                            const TileWeights& w, const float* bias, float* y,
                            int ldy) {
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < w.out(); ++j) {
      float sum = bias != nullptr ? bias[j] : 0.f;
      for (int p = 0; p < w.in(); ++p) {
        uint16_t x_high, x_rest, w_high, w_rest;
        Split(x[static_cast<size_t>(i) * ldx + p], x_high, x_rest);
        Split(HalfToFloat(w.block(j / TileWeights::kColumns,
                                  p / TileWeights::kDepth)
                              [TileWeights::OffsetInBlock(j, p)]),
              w_high, w_rest);
        const float a_high = Bfloat16ToFloat(x_high);
        sum += a_high * Bfloat16ToFloat(w_high) +
               a_high * Bfloat16ToFloat(w_rest) +
               Bfloat16ToFloat(x_rest) * Bfloat16ToFloat(w_high);
      }
      y[static_cast<size_t>(i) * ldy + j] = sum;
    }
  }
}

}  // namespace taaco::kernels
