#ifndef TAACO_COMMON_CORE_KERNELS_CPU_FEATURES_H_
#define TAACO_COMMON_CORE_KERNELS_CPU_FEATURES_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace taaco::kernels {

// The sets of vector instructions the model's kernels are written for, from
// slowest to fastest. Each level needs everything the one before needs.
enum class KernelLevel {
  kPortable,  // plain C++: any CPU
  kAvx2,      // AVX2, FMA and F16C (half-float conversions)
  kAvx512,    // AVX-512 F, BW, DQ and VL
  kAmx,       // AVX-512 with BF16, and the AMX-BF16 matrix units
};

inline constexpr KernelLevel kAllKernelLevels[] = {
    KernelLevel::kPortable, KernelLevel::kAvx2, KernelLevel::kAvx512,
    KernelLevel::kAmx};

// "portable", "avx2", "avx512", "amx".
absl::string_view KernelLevelName(KernelLevel level);
// The inverse of KernelLevelName; INVALID_ARGUMENT for any other text.
absl::StatusOr<KernelLevel> ParseKernelLevel(absl::string_view name);

// What this CPU has and what the operating system lets this process use:
// CPUID alone is not enough, since the OS must save the wide registers on
// a context switch (XCR0) and, for AMX, grant the tile state on request.
struct CpuFeatures {
  bool avx2 = false, fma = false, f16c = false;
  bool avx512f = false, avx512bw = false, avx512dq = false, avx512vl = false;
  bool avx512bf16 = false;
  bool amx_tile = false, amx_bf16 = false;
  bool os_saves_avx = false;     // XCR0: SSE and AVX state
  bool os_saves_avx512 = false;  // XCR0: opmask and ZMM state
  bool os_grants_amx = false;    // XCR0 tile state, and the permission asked

  // Read once per process (the AMX permission is requested then).
  static const CpuFeatures& OfThisProcess();

  bool Supports(KernelLevel level) const;
  // The features `level` needs that are missing, e.g. "avx512f, avx512bw";
  // empty when Supports(level).
  std::string MissingFor(KernelLevel level) const;
};

// Every level this process can run, slowest first (portable always).
std::vector<KernelLevel> SupportedKernelLevels();

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_CPU_FEATURES_H_
