#include "common/core/kernels/packed_weights.h"

#include <algorithm>
#include <vector>

namespace taaco::kernels {

PackedWeights::PackedWeights(const float* weight, int out, int in, Use use,
                             const Kernels& kernels)
    : kernels_(&kernels),
      format_(use == Use::kAllTokenRows ? kernels.token_rows_format
                                        : kernels.one_row_format),
      in_(in),
      out_(out),
      stride_((out + 15) / 16 * 16) {
  if (format_ == WeightFormat::kTiles) {
    tiles_ = TileWeights(weight, out, in, kernels.float_to_half);
    return;
  }
  // Transposed, so that a product reads each input's weights as one row.
  std::vector<float> row(stride_, 0.f);
  if (format_ == WeightFormat::kHalf) {
    halves_ = AlignedArray<uint16_t>(static_cast<size_t>(in) * stride_);
  } else {
    floats_ = AlignedArray<float>(static_cast<size_t>(in) * stride_);
  }
  for (int p = 0; p < in; ++p) {
    for (int j = 0; j < out; ++j)
      row[j] = weight[static_cast<size_t>(j) * in + p];
    if (format_ == WeightFormat::kHalf) {
      kernels.float_to_half(row.data(),
                            halves_.data() + static_cast<size_t>(p) * stride_,
                            stride_);
    } else {
      std::copy(row.begin(), row.end(),
                floats_.data() + static_cast<size_t>(p) * stride_);
    }
  }
}

void PackedWeights::Multiply(int n, const float* x, int ldx, const float* bias,
                             float* y, int ldy) const {
  switch (format_) {
    case WeightFormat::kTiles:
      kernels_->multiply_tiles(n, x, ldx, tiles_, bias, y, ldy);
      return;
    case WeightFormat::kHalf:
      kernels_->multiply_half(n, in_, out_, x, ldx, halves_.data(), stride_,
                              bias, y, ldy);
      return;
    case WeightFormat::kFloat:
      kernels_->multiply_float(n, in_, out_, x, ldx, floats_.data(), stride_,
                               bias, y, ldy);
      return;
  }
}

}  // namespace taaco::kernels
