#include "common/core/packed_weights.h"

namespace taaco::nn {

PackedWeights::PackedWeights(const Matrix<float>& weight, Use use) {
  if (use == Use::kAllTokenRows && TileProductsAvailable()) {
    tiles_ = TileWeights(weight);
  } else {
    half_ = HalfWeights(weight);
  }
}

void PackedWeights::Multiply(int n, const float* x, int ldx, const float* bias,
                             float* y, int ldy) const {
  if (on_tiles()) {
    MultiplyTiles(n, x, ldx, tiles_, bias, y, ldy);
  } else {
    MultiplyHalf(n, x, ldx, half_, bias, y, ldy);
  }
}

}  // namespace taaco::nn
