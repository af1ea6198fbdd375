#ifndef TAACO_COMMON_CORE_KERNELS_PACKED_WEIGHTS_H_
#define TAACO_COMMON_CORE_KERNELS_PACKED_WEIGHTS_H_

#include <cstdint>

#include "common/core/kernels/aligned_array.h"
#include "common/core/kernels/kernels.h"
#include "common/core/kernels/tile_weights.h"

namespace taaco::kernels {

// A Linear weight packed for Predict's products in the format its kernel
// level reads fastest (Kernels::one_row_format / token_rows_format): the
// transposed weight (in x out, rows zero-padded to a multiple of 16
// columns) as floats or half floats, or half floats in AMX tile order.
// A served model's weights are read from memory once per prediction (there
// are too many models to stay in cache), so half floats halve the bytes
// that the products wait for.
class PackedWeights {
 public:
  // What the weight multiplies: one row at a time, or all of a sample's
  // token rows at once (where the matrix units pay off).
  enum class Use { kOneRow, kAllTokenRows };

  PackedWeights() = default;
  // From an (out x in) row-major weight as Linear holds it; `kernels` must
  // outlive this.
  PackedWeights(const float* weight, int out, int in, Use use,
                const Kernels& kernels = ActiveKernels());

  WeightFormat format() const { return format_; }
  int in() const { return in_; }
  int out() const { return out_; }

  // y = x weight^T + bias for n rows (row strides ldx, ldy); bias may be
  // null. Nothing past column out() of y is written.
  void Multiply(int n, const float* x, int ldx, const float* bias, float* y,
                int ldy) const;

 private:
  const Kernels* kernels_ = nullptr;
  WeightFormat format_ = WeightFormat::kFloat;
  int in_ = 0;
  int out_ = 0;
  int stride_ = 0;                 // of the transposed rows, kFloat and kHalf
  AlignedArray<float> floats_;     // kFloat
  AlignedArray<uint16_t> halves_;  // kHalf
  TileWeights tiles_;              // kTiles
};

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_PACKED_WEIGHTS_H_
