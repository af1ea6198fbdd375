#ifndef TAACO_COMMON_CORE_TILE_GEMM_H_
#define TAACO_COMMON_CORE_TILE_GEMM_H_

#include <cstdint>

#include "common/core/nn_tensor.h"
#include "common/util/huge_page_arena.h"

namespace taaco::nn {

// Whether this CPU has AMX-BF16 matrix units and the kernel lets this
// process use them (asked once per process).
bool TileProductsAvailable();

// Round to nearest even, as the CPU's conversion does (NaN stays NaN).
uint16_t FloatToBfloat16(float value);
float Bfloat16ToFloat(uint16_t value);

// A Linear weight laid out for the AMX tile product, for Predict's products
// over all of a sample's token rows. The weights are half floats, as in
// HalfWeights (the same bytes, the same rounding), stored in the order the
// tile product reads: for each column tile (16 outputs) and depth tile (32
// inputs), a block of 16 rows of 16 column pairs (inputs 2r and 2r+1 of
// each column side by side). Zero beyond the weight's edges.
//
// The matrix units only multiply bfloat16 (8 significant bits). A half
// float (11) is exactly the sum of two bfloat16, its high part and its
// rest, so the product splits each block into those two just before using
// it, and the input rows the same way (to about 16 bits); three tile
// products (high·high, high·rest, rest·high) then give what the half-float
// product gives, and the units still do them several times faster than
// AVX-512 does in float.
class TileWeights {
 public:
  static constexpr int kColumns = 16;  // outputs per tile
  static constexpr int kDepth = 32;    // inputs per tile
  static constexpr int kTileElements = kColumns * kDepth;

  TileWeights() = default;
  // From a (out x in) weight as Linear holds it.
  explicit TileWeights(const Matrix<float>& weight);

  int in() const { return in_; }
  int out() const { return out_; }
  int column_tiles() const { return (out_ + kColumns - 1) / kColumns; }
  int depth_tiles() const { return (in_ + kDepth - 1) / kDepth; }
  // The half floats of a block.
  const uint16_t* block(int column_tile, int depth_tile) const {
    return data_.data() + BlockOffset(column_tile, depth_tile);
  }

 private:
  size_t BlockOffset(int column_tile, int depth_tile) const {
    return (static_cast<size_t>(column_tile) * depth_tiles() + depth_tile) *
           kTileElements;
  }

  int in_ = 0;
  int out_ = 0;
  HugePageArray<uint16_t> data_;
};

// y[i][j] = bias[j] + sum_p x[i][p] * weight[j][p] for i < n, j < w.out(),
// with row strides ldx and ldy; bias may be null. On the matrix units: only
// where TileProductsAvailable().
void MultiplyTiles(int n, const float* x, int ldx, const TileWeights& w,
                   const float* bias, float* y, int ldy);

// The same arithmetic (the same splits, three products per pair) in plain
// C++: what the tests hold the tile version to, and check the layout with
// on any CPU.
void MultiplyTilesPortable(int n, const float* x, int ldx, const TileWeights& w,
                           const float* bias, float* y, int ldy);

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_TILE_GEMM_H_
