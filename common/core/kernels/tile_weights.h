#ifndef TAACO_COMMON_CORE_KERNELS_TILE_WEIGHTS_H_
#define TAACO_COMMON_CORE_KERNELS_TILE_WEIGHTS_H_

#include <cstddef>
#include <cstdint>

#include "common/core/kernels/aligned_array.h"

namespace taaco::kernels {

// A Linear weight laid out for the AMX tile product, for Predict's products
// over all of a sample's token rows. The weights are half floats, as at the
// other vector levels (the same bytes, the same rounding), stored in the
// order the tile product reads: for each column tile (16 outputs) and depth
// tile (32 inputs), a block of 16 rows of 16 column pairs (inputs 2r and
// 2r+1 of each column side by side). Zero beyond the weight's edges.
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
  // From an (out x in) row-major weight as Linear holds it; `to_half`
  // converts a row (Kernels::float_to_half).
  TileWeights(const float* weight, int out, int in,
              void (*to_half)(const float*, uint16_t*, int));

  int in() const { return in_; }
  int out() const { return out_; }
  int column_tiles() const { return (out_ + kColumns - 1) / kColumns; }
  int depth_tiles() const { return (in_ + kDepth - 1) / kDepth; }
  // The half floats of a block.
  const uint16_t* block(int column_tile, int depth_tile) const {
    return data_.data() + BlockOffset(column_tile, depth_tile);
  }
  // Where element (column, input) of the weight sits in its block.
  static size_t OffsetInBlock(int column, int input) {
    return static_cast<size_t>(input % kDepth / 2) * (2 * kColumns) +
           static_cast<size_t>(column % kColumns) * 2 + input % 2;
  }

 private:
  size_t BlockOffset(int column_tile, int depth_tile) const {
    return (static_cast<size_t>(column_tile) * depth_tiles() + depth_tile) *
           kTileElements;
  }

  int in_ = 0;
  int out_ = 0;
  AlignedArray<uint16_t> data_;
};

// The tile product's arithmetic (the same splits, three products per pair)
// in plain C++: what the tests hold the AMX kernel to, on any CPU.
void MultiplyTilesReference(int n, const float* x, int ldx,
                            const TileWeights& w, const float* bias, float* y,
                            int ldy);

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_TILE_WEIGHTS_H_
