// The AMX level: the AVX-512 kernels, plus Predict's products over all of
// a sample's token rows on the AMX-BF16 matrix units (TileWeights explains
// the three bfloat16 products that reproduce the half-float one).
// Everything inside the target pragma runs only where the CPU features
// module found AVX-512 BF16 (the row and block splits) and, for the tile
// kernel, the matrix units with the OS's permission.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "common/core/kernels/aligned_buffer.h"
#include "common/core/kernels/kernels.h"
#include "common/core/kernels/tile_row_split.h"
#include "common/core/kernels/tile_weights.h"

#if defined(__x86_64__)
#include <immintrin.h>

namespace taaco::kernels {
namespace {

constexpr int kTileRows = 16;

int PaddedRows(int n) { return (n + kTileRows - 1) / kTileRows * kTileRows; }
int SplitWidth(int k) {
  return (k + TileWeights::kDepth - 1) / TileWeights::kDepth *
         TileWeights::kDepth;
}

}  // namespace

namespace internal {

size_t TileRowSplitSize(int n, int k) {
  return static_cast<size_t>(PaddedRows(n)) * SplitWidth(k);
}

int TileRowSplitWidth(int k) { return SplitWidth(k); }

}  // namespace internal
}  // namespace taaco::kernels

#if defined(__clang__)
#pragma clang attribute push(                                             \
    __attribute__((target(                                                \
        "avx2,fma,f16c,avx512f,avx512bw,avx512dq,avx512vl,avx512bf16"))), \
    apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target( \
    "avx2,fma,f16c,avx512f,avx512bw,avx512dq,avx512vl,avx512bf16")
#endif

namespace taaco::kernels {
namespace {

struct alignas(64) TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t bytes_per_row[16] = {};
  uint8_t rows[16] = {};
};

// Per thread: the split rows, and the bias padded to whole column tiles.
struct TileScratch {
  AlignedBuffer<uint16_t> high, rest;
  AlignedBuffer<float> bias;
};

TileScratch& ThreadScratch() {
  thread_local TileScratch scratch;
  return scratch;
}

// Sixteen bfloat16 as floats (exact: a bfloat16 is a float's top half).
// The masked forms throughout: GCC 12 warns about the unmasked ones'
// undefined pass-through operand.
inline __m512 Bfloat16sToFloats(__m256i bfloat) {
  return _mm512_castsi512_ps(_mm512_maskz_slli_epi32(
      0xffff, _mm512_maskz_cvtepu16_epi32(0xffff, bfloat), 16));
}

// x's rows split into bfloat16 high and rest parts, row-major with `width`
// (whole depth tiles) per row, rows padded to `padded_rows`; zeros in the
// padding. Stores are unaligned: the scratch's alignment is a matter of
// speed, never of correctness.
void SplitRows(int n, int padded_rows, int k, int width, const float* x,
               int ldx, uint16_t* high, uint16_t* rest) {
  for (int r = 0; r < padded_rows; ++r) {
    for (int c = 0; c < width; c += 16) {
      int valid = r < n ? k - c : 0;
      valid = valid < 0 ? 0 : (valid > 16 ? 16 : valid);
      const __mmask16 mask = static_cast<__mmask16>((1u << valid) - 1);
      const __m512 value =
          _mm512_maskz_loadu_ps(mask, x + static_cast<size_t>(r) * ldx + c);
      const __m256i value_high = (__m256i)_mm512_cvtneps_pbh(value);
      const __m256i value_rest = (__m256i)_mm512_cvtneps_pbh(
          _mm512_sub_ps(value, Bfloat16sToFloats(value_high)));
      const size_t at = static_cast<size_t>(r) * width + c;
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(high + at), value_high);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(rest + at), value_rest);
    }
  }
}

// Splits the rows into the thread's scratch (grown as needed).
void SplitIntoScratch(int n, int k, const float* x, int ldx,
                      TileScratch& scratch) {
  const int padded_rows = PaddedRows(n);
  const int width = SplitWidth(k);
  const size_t size = static_cast<size_t>(padded_rows) * width;
  SplitRows(n, padded_rows, k, width, x, ldx, scratch.high.Fit(size),
            scratch.rest.Fit(size));
}

// A weight block's half floats as the two bfloat16 tiles whose sum they
// are (high, then rest), into `split`.
void SplitBlock(const uint16_t* block, uint16_t* split) {
  for (int i = 0; i < TileWeights::kTileElements; i += 32) {
    const __m512i halves =
        _mm512_loadu_si512(reinterpret_cast<const void*>(block + i));
    const __m512 first = _mm512_maskz_cvtph_ps(
        0xffff, _mm512_maskz_extracti64x4_epi64(0xf, halves, 0));
    const __m512 second = _mm512_maskz_cvtph_ps(
        0xffff, _mm512_maskz_extracti64x4_epi64(0xf, halves, 1));
    const __m512i high = (__m512i)_mm512_cvtne2ps_pbh(second, first);
    const __m512 first_rest = _mm512_sub_ps(
        first,
        Bfloat16sToFloats(_mm512_maskz_extracti64x4_epi64(0xf, high, 0)));
    const __m512 second_rest = _mm512_sub_ps(
        second,
        Bfloat16sToFloats(_mm512_maskz_extracti64x4_epi64(0xf, high, 1)));
    _mm512_storeu_si512(split + i, high);
    _mm512_storeu_si512(split + TileWeights::kTileElements + i,
                        (__m512i)_mm512_cvtne2ps_pbh(second_rest, first_rest));
  }
}

// Tiles 0-2 accumulate one column tile of up to three row tiles; 4 and 5
// hold a row tile's high and rest parts; 6 and 7 a weight block's high and
// rest parts. Rows inside, so each weight block is read and split once per
// product: a served model's weights are usually not in cache.
#define TAACO_TILE_ROWS(c)                                             \
  do {                                                                 \
    const size_t offset = static_cast<size_t>(c) * kTileRows * width + \
                          depth * TileWeights::kDepth;                 \
    _tile_loadd(4, high + offset, split_stride);                       \
    _tile_loadd(5, rest + offset, split_stride);                       \
    _tile_dpbf16ps(c, 4, 6);                                           \
    _tile_dpbf16ps(c, 4, 7);                                           \
    _tile_dpbf16ps(c, 5, 6);                                           \
  } while (0)

__attribute__((target("amx-tile,amx-bf16"))) void TileKernel(
    int n, const float* x, int ldx, const TileWeights& w, const float* bias,
    float* y, int ldy) {
  TileScratch& scratch = ThreadScratch();
  SplitIntoScratch(n, w.in(), x, ldx, scratch);
  const int row_tiles = PaddedRows(n) / kTileRows;
  const int depth_tiles = w.depth_tiles();
  const int width = depth_tiles * TileWeights::kDepth;
  const int column_tiles = w.column_tiles();
  // The accumulators start from the bias, loaded as a tile whose rows all
  // read the same 16 floats (row stride 0).
  const int padded_columns = column_tiles * TileWeights::kColumns;
  float* padded_bias = scratch.bias.Fit(padded_columns);
  for (int j = 0; j < padded_columns; ++j) {
    padded_bias[j] = bias != nullptr && j < w.out() ? bias[j] : 0.f;
  }

  TileConfig config;
  for (int t = 0; t < 8; ++t) {
    config.bytes_per_row[t] = 64;
    config.rows[t] = kTileRows;
  }
  _tile_loadconfig(&config);
  alignas(64) float bounce[kTileRows * TileWeights::kColumns];
  alignas(64) uint16_t split[2 * TileWeights::kTileElements];
  const long split_stride = static_cast<long>(width) * sizeof(uint16_t);
  for (int first_tile = 0; first_tile < row_tiles; first_tile += 3) {
    const int count = row_tiles - first_tile < 3 ? row_tiles - first_tile : 3;
    const uint16_t* high = scratch.high.data() +
                           static_cast<size_t>(first_tile) * kTileRows * width;
    const uint16_t* rest = scratch.rest.data() +
                           static_cast<size_t>(first_tile) * kTileRows * width;
    for (int column_tile = 0; column_tile < column_tiles; ++column_tile) {
      const int first_column = column_tile * TileWeights::kColumns;
      const float* tile_bias = padded_bias + first_column;
      _tile_loadd(0, tile_bias, 0);
      if (count > 1) _tile_loadd(1, tile_bias, 0);
      if (count > 2) _tile_loadd(2, tile_bias, 0);
      for (int depth = 0; depth < depth_tiles; ++depth) {
        SplitBlock(w.block(column_tile, depth), split);
        _tile_loadd(6, split, 64);
        _tile_loadd(7, split + TileWeights::kTileElements, 64);
        TAACO_TILE_ROWS(0);
        if (count > 1) TAACO_TILE_ROWS(1);
        if (count > 2) TAACO_TILE_ROWS(2);
      }
      const int columns = w.out() - first_column < TileWeights::kColumns
                              ? w.out() - first_column
                              : TileWeights::kColumns;
      for (int c = 0; c < count; ++c) {
        const int first_row = (first_tile + c) * kTileRows;
        const int rows = n - first_row < kTileRows ? n - first_row : kTileRows;
        float* target = y + static_cast<size_t>(first_row) * ldy + first_column;
        const bool whole =
            rows == kTileRows && columns == TileWeights::kColumns;
        float* store = whole ? target : bounce;
        const long stride = whole ? static_cast<long>(ldy) * sizeof(float) : 64;
        switch (c) {
          case 0:
            _tile_stored(0, store, stride);
            break;
          case 1:
            _tile_stored(1, store, stride);
            break;
          default:
            _tile_stored(2, store, stride);
            break;
        }
        if (!whole) {
          for (int r = 0; r < rows; ++r) {
            std::memcpy(target + static_cast<size_t>(r) * ldy,
                        bounce + r * TileWeights::kColumns,
                        sizeof(float) * columns);
          }
        }
      }
    }
  }
  // Released, so that a context switch need not save 8 KB of tile state.
  _tile_release();
  scratch.high.ShrinkTo(kKeptScratchFloats);
  scratch.rest.ShrinkTo(kKeptScratchFloats);
}

#undef TAACO_TILE_ROWS

}  // namespace

namespace internal {

void SplitRowsForTiles(int n, int k, const float* x, int ldx, uint16_t* high,
                       uint16_t* rest) {
  TileScratch& scratch = ThreadScratch();
  SplitIntoScratch(n, k, x, ldx, scratch);
  const size_t size = TileRowSplitSize(n, k);
  std::memcpy(high, scratch.high.data(), size * sizeof(uint16_t));
  std::memcpy(rest, scratch.rest.data(), size * sizeof(uint16_t));
}

}  // namespace internal
}  // namespace taaco::kernels

#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif

namespace taaco::kernels {

// Outside the target region: building the table must run on any CPU.
const Kernels& AmxKernels() {
  static const Kernels kernels = [] {
    Kernels table = Avx512Kernels();
    table.level = KernelLevel::kAmx;
    table.token_rows_format = WeightFormat::kTiles;
    table.multiply_tiles = TileKernel;
    return table;
  }();
  return kernels;
}

}  // namespace taaco::kernels

#endif  // defined(__x86_64__)
