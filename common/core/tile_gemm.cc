#include "common/core/tile_gemm.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "common/core/small_gemm.h"

#if defined(__x86_64__)
#include <immintrin.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace taaco::nn {
namespace {

// Where element (column, input) of a weight sits in its tile block.
size_t OffsetInBlock(int column, int input) {
  return static_cast<size_t>(input % TileWeights::kDepth / 2) *
             (2 * TileWeights::kColumns) +
         static_cast<size_t>(column % TileWeights::kColumns) * 2 + input % 2;
}

void Split(float value, uint16_t& high, uint16_t& rest) {
  high = FloatToBfloat16(value);
  rest = FloatToBfloat16(value - Bfloat16ToFloat(high));
}

}  // namespace

uint16_t FloatToBfloat16(float value) {
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  if ((bits & 0x7fffffffu) > 0x7f800000u) {  // NaN: keep it one
    return static_cast<uint16_t>((bits >> 16) | 0x40u);
  }
  bits += 0x7fffu + ((bits >> 16) & 1u);
  return static_cast<uint16_t>(bits >> 16);
}

float Bfloat16ToFloat(uint16_t value) {
  const uint32_t bits = static_cast<uint32_t>(value) << 16;
  float result;
  std::memcpy(&result, &bits, sizeof(result));
  return result;
}

TileWeights::TileWeights(const Matrix<float>& weight)
    : in_(static_cast<int>(weight.cols())),
      out_(static_cast<int>(weight.rows())),
      data_(static_cast<size_t>(column_tiles()) * depth_tiles() *
            kTileElements) {
  // Every model load packs its weights: converted 16 at a time by the CPU
  // (HalfWeights), then each half moved to its place in tile order.
  const HalfWeights half(weight);
  for (int input = 0; input < in_; ++input) {
    const uint16_t* row =
        half.data() + static_cast<size_t>(input) * half.stride();
    for (int column = 0; column < out_; ++column) {
      data_.data()[BlockOffset(column / kColumns, input / kDepth) +
                   OffsetInBlock(column, input)] = row[column];
    }
  }
}

void MultiplyTilesPortable(int n, const float* x, int ldx, const TileWeights& w,
                           const float* bias, float* y, int ldy) {
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < w.out(); ++j) {
      float sum = bias != nullptr ? bias[j] : 0.f;
      for (int p = 0; p < w.in(); ++p) {
        uint16_t x_high, x_rest, w_high, w_rest;
        Split(x[i * ldx + p], x_high, x_rest);
        Split(
            HalfToFloat(w.block(j / TileWeights::kColumns,
                                p / TileWeights::kDepth)[OffsetInBlock(j, p)]),
            w_high, w_rest);
        const float a_high = Bfloat16ToFloat(x_high);
        sum += a_high * Bfloat16ToFloat(w_high) +
               a_high * Bfloat16ToFloat(w_rest) +
               Bfloat16ToFloat(x_rest) * Bfloat16ToFloat(w_high);
      }
      y[i * ldy + j] = sum;
    }
  }
}

#if defined(__x86_64__)
namespace {

constexpr int kTileRows = 16;
constexpr long kArchRequestPermission = 0x1023;  // ARCH_REQ_XCOMP_PERM
constexpr long kTileDataFeature = 18;            // XFEATURE_XTILEDATA

struct alignas(64) TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t bytes_per_row[16] = {};
  uint8_t rows[16] = {};
};

using AlignedBuffer16 =
    std::vector<uint16_t, Eigen::aligned_allocator<uint16_t>>;
using AlignedBufferF = std::vector<float, Eigen::aligned_allocator<float>>;

// Per thread, grown to the largest product seen: the split rows and the
// bias repeated per tile column, padded.
struct TileScratch {
  AlignedBuffer16 high, rest;
  AlignedBufferF bias;
};

// Sixteen bfloat16 as floats (exact: a bfloat16 is a float's top half).
// The masked forms throughout: GCC 12 warns about the unmasked ones'
// undefined pass-through operand.
__attribute__((target("avx512f,avx512bw"))) inline __m512 Bfloat16sToFloats(
    __m256i bfloat) {
  return _mm512_castsi512_ps(_mm512_maskz_slli_epi32(
      0xffff, _mm512_maskz_cvtepu16_epi32(0xffff, bfloat), 16));
}

// x's rows split into bfloat16 high and rest parts, row-major with
// `width` (whole depth tiles) per row, rows padded to whole row tiles;
// zeros in the padding.
__attribute__((target("avx512f,avx512bw,avx512bf16"))) void SplitRows(
    int n, int padded_rows, int k, int width, const float* x, int ldx,
    uint16_t* high, uint16_t* rest) {
  for (int r = 0; r < padded_rows; ++r) {
    for (int c = 0; c < width; c += 16) {
      const int valid = r < n ? std::clamp(k - c, 0, 16) : 0;
      const __mmask16 mask = static_cast<__mmask16>((1u << valid) - 1);
      const __m512 value = _mm512_maskz_loadu_ps(mask, x + r * ldx + c);
      const __m256i value_high = (__m256i)_mm512_cvtneps_pbh(value);
      const __m256i value_rest = (__m256i)_mm512_cvtneps_pbh(
          _mm512_sub_ps(value, Bfloat16sToFloats(value_high)));
      _mm256_store_si256(reinterpret_cast<__m256i*>(high + r * width + c),
                         value_high);
      _mm256_store_si256(reinterpret_cast<__m256i*>(rest + r * width + c),
                         value_rest);
    }
  }
}

// A weight block's half floats as the two bfloat16 tiles whose sum they
// are (high, then rest), into `split` (64-byte aligned).
__attribute__((target("avx512f,avx512bw,avx512bf16"))) void SplitBlock(
    const uint16_t* block, uint16_t* split) {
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
    _mm512_store_si512(split + i, high);
    _mm512_store_si512(split + TileWeights::kTileElements + i,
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

__attribute__((target("amx-tile,amx-bf16,avx512f,avx512bw,avx512bf16"))) void
TileKernel(int n, const float* x, int ldx, const TileWeights& w,
           const float* bias, float* y, int ldy) {
  thread_local TileScratch scratch;
  const int row_tiles = (n + kTileRows - 1) / kTileRows;
  const int padded_rows = row_tiles * kTileRows;
  const int depth_tiles = w.depth_tiles();
  const int width = depth_tiles * TileWeights::kDepth;
  const int column_tiles = w.column_tiles();
  const size_t split_size = static_cast<size_t>(padded_rows) * width;
  if (scratch.high.size() < split_size) {
    scratch.high.resize(split_size);
    scratch.rest.resize(split_size);
  }
  SplitRows(n, padded_rows, w.in(), width, x, ldx, scratch.high.data(),
            scratch.rest.data());
  // The accumulators start from the bias, loaded as a tile whose rows all
  // read the same 16 floats (row stride 0).
  const size_t padded_columns =
      static_cast<size_t>(column_tiles) * TileWeights::kColumns;
  scratch.bias.assign(padded_columns, 0.f);
  if (bias != nullptr) std::copy(bias, bias + w.out(), scratch.bias.begin());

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
    const int count = std::min(3, row_tiles - first_tile);
    const uint16_t* high = scratch.high.data() +
                           static_cast<size_t>(first_tile) * kTileRows * width;
    const uint16_t* rest = scratch.rest.data() +
                           static_cast<size_t>(first_tile) * kTileRows * width;
    for (int column_tile = 0; column_tile < column_tiles; ++column_tile) {
      const int first_column = column_tile * TileWeights::kColumns;
      const float* tile_bias = scratch.bias.data() + first_column;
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
      const int columns =
          std::min(TileWeights::kColumns, w.out() - first_column);
      for (int c = 0; c < count; ++c) {
        const int first_row = (first_tile + c) * kTileRows;
        const int rows = std::min(kTileRows, n - first_row);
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
            std::copy(bounce + r * TileWeights::kColumns,
                      bounce + r * TileWeights::kColumns + columns,
                      target + static_cast<size_t>(r) * ldy);
          }
        }
      }
    }
  }
  // Released, so that a context switch need not save 8 KB of tile state.
  _tile_release();
}

#undef TAACO_TILE_ROWS

bool AskForTiles() {
  if (!__builtin_cpu_supports("avx512bf16")) return false;
  unsigned eax, ebx, ecx, edx;
  // CPUID leaf 7: EDX bit 22 AMX-BF16, bit 24 AMX-TILE.
  __asm__ volatile("cpuid"
                   : "=a"(eax), "=b"(ebx), "=c"(ecx), "=d"(edx)
                   : "a"(7), "c"(0));
  if ((edx & (1u << 22)) == 0 || (edx & (1u << 24)) == 0) return false;
  return syscall(SYS_arch_prctl, kArchRequestPermission, kTileDataFeature) == 0;
}

}  // namespace

bool TileProductsAvailable() {
  static const bool available = AskForTiles();
  return available;
}

void MultiplyTiles(int n, const float* x, int ldx, const TileWeights& w,
                   const float* bias, float* y, int ldy) {
  TileKernel(n, x, ldx, w, bias, y, ldy);
}

#else

bool TileProductsAvailable() { return false; }

void MultiplyTiles(int n, const float* x, int ldx, const TileWeights& w,
                   const float* bias, float* y, int ldy) {
  MultiplyTilesPortable(n, x, ldx, w, bias, y, ldy);
}

#endif

}  // namespace taaco::nn
