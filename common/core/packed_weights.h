#ifndef TAACO_COMMON_CORE_PACKED_WEIGHTS_H_
#define TAACO_COMMON_CORE_PACKED_WEIGHTS_H_

#include "common/core/nn_tensor.h"
#include "common/core/small_gemm.h"
#include "common/core/tile_gemm.h"

namespace taaco::nn {

// A Linear weight packed for Predict's products, in the form that is
// fastest for how it is used: a weight that multiplies all of a sample's
// token rows goes to the AMX matrix units where the CPU has them
// (TileWeights: the same half floats, in tile order); a weight that
// multiplies one row, and every weight on other CPUs, is multiplied by
// AVX-512 (HalfWeights), which is faster for a single row.
class PackedWeights {
 public:
  enum class Use { kOneRow, kAllTokenRows };

  PackedWeights() = default;
  // From a (out x in) weight as Linear holds it.
  PackedWeights(const Matrix<float>& weight, Use use);

  bool on_tiles() const { return tiles_.out() > 0; }
  int in() const { return on_tiles() ? tiles_.in() : half_.in(); }
  int out() const { return on_tiles() ? tiles_.out() : half_.out(); }

  // y = x weight^T + bias for n rows (see MultiplyHalf); bias may be null.
  void Multiply(int n, const float* x, int ldx, const float* bias, float* y,
                int ldy) const;

 private:
  HalfWeights half_;   // empty when on tiles
  TileWeights tiles_;  // empty otherwise
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_PACKED_WEIGHTS_H_
