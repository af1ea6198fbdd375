#ifndef TAACO_COMMON_CORE_KERNELS_KERNELS_H_
#define TAACO_COMMON_CORE_KERNELS_KERNELS_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "common/core/kernels/cpu_features.h"

namespace taaco::kernels {

class TileWeights;

// How a level stores a weight matrix for its products.
enum class WeightFormat : uint8_t {
  kFloat,  // floats: where the CPU cannot convert half floats itself
  kHalf,   // IEEE half floats, converted by the CPU as they are read
  kTiles,  // half floats in the AMX tile order (TileWeights)
};

// The model's hot loops at one KernelLevel, as function pointers: the
// process picks one table at start-up (ActiveKernels) and every product,
// softmax and normalization of training and Predict goes through it.
//
// Matrices are row-major with the given row strides (in elements). No
// pointer needs any alignment, and nothing is written outside the n x m
// block of an output.
struct Kernels {
  KernelLevel level = KernelLevel::kPortable;
  // How PackedWeights stores weights that multiply one row at a time, and
  // weights that multiply all of a sample's token rows.
  WeightFormat one_row_format = WeightFormat::kFloat;
  WeightFormat token_rows_format = WeightFormat::kFloat;

  // to[i] = FloatToHalf(from[i]) for i < count.
  void (*float_to_half)(const float* from, uint16_t* to, int count) = nullptr;

  // y[i][j] = bias[j] + sum_p x[i][p] * w[p][j] for i < n, j < m, with w
  // k x m; bias may be null.
  void (*multiply_float)(int n, int k, int m, const float* x, int ldx,
                         const float* w, int ldw, const float* bias, float* y,
                         int ldy) = nullptr;
  // The same for half-float w whose rows are zero-padded to ldw, a multiple
  // of 16 (whole vectors are read up to the padding).
  void (*multiply_half)(int n, int k, int m, const float* x, int ldx,
                        const uint16_t* w, int ldw, const float* bias, float* y,
                        int ldy) = nullptr;
  // y = bias + x w^T for n rows, w in tile order; only where
  // token_rows_format is kTiles.
  void (*multiply_tiles)(int n, const float* x, int ldx, const TileWeights& w,
                         const float* bias, float* y, int ldy) = nullptr;

  // In place, for `rows` rows `stride` floats apart: each row's first n
  // entries become softmax(scale * entries).
  void (*softmax_rows)(int rows, int n, int stride, float scale,
                       float* data) = nullptr;
  // y = (z - mean(z)) / sqrt(var(z) + epsilon) * gain + bias for the row
  // z = a + b of `width` floats; y may be a or b.
  void (*add_and_normalize)(int width, const float* a, const float* b,
                            const float* gain, const float* bias,
                            float epsilon, float* y) = nullptr;
  // C = alpha op(A) op(B) + beta C with op(A) n x k and op(B) k x m;
  // op(X) is X transposed where asked. With beta == 0, C is only written.
  void (*gemm)(bool transpose_a, bool transpose_b, int n, int m, int k,
               float alpha, const float* a, int lda, const float* b, int ldb,
               float beta, float* c, int ldc) = nullptr;
};

// The environment variable that forces a level, e.g. TAACO_KERNELS=avx2.
inline constexpr char kKernelLevelVariable[] = "TAACO_KERNELS";

// The kernels of this process: the level TAACO_KERNELS names, else the
// fastest this CPU supports; chosen once, on first use. A level the CPU
// lacks, or an unknown name, ends the process with a message (running it
// would fault on the first unsupported instruction); services call
// InitKernels first to refuse cleanly instead.
const Kernels& ActiveKernels();

// Makes the choice now. FAILED_PRECONDITION naming the missing CPU
// features when TAACO_KERNELS asks for a level this CPU lacks,
// INVALID_ARGUMENT for an unknown name.
absl::StatusOr<KernelLevel> InitKernels();

// One level's kernels, e.g. for tests comparing levels; FAILED_PRECONDITION
// if this CPU cannot run it.
absl::StatusOr<const Kernels*> KernelsFor(KernelLevel level);

// For start-up logs: the chosen level, why, and what the CPU supports.
std::string DescribeKernelChoice();

// The tables, one per level (kernels_<level>.cc); call only where
// CpuFeatures::Supports(level).
const Kernels& PortableKernels();
const Kernels& Avx2Kernels();
const Kernels& Avx512Kernels();
const Kernels& AmxKernels();

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_KERNELS_H_
