#ifndef TAACO_COMMON_CORE_KERNELS_TILE_ROW_SPLIT_H_
#define TAACO_COMMON_CORE_KERNELS_TILE_ROW_SPLIT_H_

#include <cstddef>
#include <cstdint>

namespace taaco::kernels::internal {

// The AMX product's first step, exposed for tests: x's n rows of k floats
// split into bfloat16 high and rest parts, rows padded to whole tiles (16
// rows, 32 columns), zeros in the padding, computed on the thread's
// scratch exactly as the kernel does before its tile products. It needs
// AVX-512 BF16 only (CpuFeatures::avx512bf16), not the matrix units, so
// it runs on more CPUs than the kernel itself.
size_t TileRowSplitSize(int n, int k);
// `high` and `rest` receive TileRowSplitSize(n, k) elements each, row-major
// with TileRowSplitWidth(k) per row.
int TileRowSplitWidth(int k);
void SplitRowsForTiles(int n, int k, const float* x, int ldx, uint16_t* high,
                       uint16_t* rest);

}  // namespace taaco::kernels::internal

#endif  // TAACO_COMMON_CORE_KERNELS_TILE_ROW_SPLIT_H_
