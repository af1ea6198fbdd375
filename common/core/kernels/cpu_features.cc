#include "common/core/kernels/cpu_features.h"

#include <cstdint>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

#if defined(__x86_64__)
#include <cpuid.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace taaco::kernels {
namespace {

#if defined(__x86_64__)
bool Bit(uint32_t word, int bit) { return (word >> bit) & 1u; }

uint64_t ReadXcr0() {
  uint32_t low, high;
  __asm__ volatile("xgetbv" : "=a"(low), "=d"(high) : "c"(0));
  return (static_cast<uint64_t>(high) << 32) | low;
}

CpuFeatures Detect() {
  CpuFeatures f;
  unsigned eax, ebx, ecx, edx;
  if (!__get_cpuid(1, &eax, &ebx, &ecx, &edx)) return f;
  const bool osxsave = Bit(ecx, 27);
  const bool avx = Bit(ecx, 28);
  f.fma = Bit(ecx, 12);
  f.f16c = Bit(ecx, 29);
  if (__get_cpuid_max(0, nullptr) >= 7) {
    __cpuid_count(7, 0, eax, ebx, ecx, edx);
    const unsigned max_subleaf = eax;
    f.avx2 = Bit(ebx, 5);
    f.avx512f = Bit(ebx, 16);
    f.avx512dq = Bit(ebx, 17);
    f.avx512bw = Bit(ebx, 30);
    f.avx512vl = Bit(ebx, 31);
    f.amx_bf16 = Bit(edx, 22);
    f.amx_tile = Bit(edx, 24);
    if (max_subleaf >= 1) {
      __cpuid_count(7, 1, eax, ebx, ecx, edx);
      f.avx512bf16 = Bit(eax, 5);
    }
  }
  if (osxsave) {
    const uint64_t xcr0 = ReadXcr0();
    f.os_saves_avx = avx && (xcr0 & 0x6) == 0x6;
    f.os_saves_avx512 = f.os_saves_avx && (xcr0 & 0xe0) == 0xe0;
    // Linux enables the tile state in XCR0 but hands it to a process only
    // once asked (ARCH_REQ_XCOMP_PERM for XFEATURE_XTILEDATA).
    constexpr long kArchRequestPermission = 0x1023;
    constexpr long kTileDataFeature = 18;
    const bool tiles_in_xcr0 = (xcr0 & (uint64_t{3} << 17)) == (uint64_t{3} << 17);
    f.os_grants_amx =
        f.amx_tile && f.amx_bf16 && tiles_in_xcr0 &&
        syscall(SYS_arch_prctl, kArchRequestPermission, kTileDataFeature) == 0;
  }
  return f;
}
#else
CpuFeatures Detect() { return {}; }
#endif

// The features a level needs beyond the previous level, by name.
std::vector<std::pair<const char*, bool>> Requirements(const CpuFeatures& f,
                                                       KernelLevel level) {
  switch (level) {
    case KernelLevel::kPortable:
      return {};
    case KernelLevel::kAvx2:
      return {{"avx2", f.avx2},
              {"fma", f.fma},
              {"f16c", f.f16c},
              {"OS support for AVX state", f.os_saves_avx}};
    case KernelLevel::kAvx512:
      return {{"avx512f", f.avx512f},
              {"avx512bw", f.avx512bw},
              {"avx512dq", f.avx512dq},
              {"avx512vl", f.avx512vl},
              {"OS support for AVX-512 state", f.os_saves_avx512}};
    case KernelLevel::kAmx:
      return {{"avx512bf16", f.avx512bf16},
              {"amx-tile", f.amx_tile},
              {"amx-bf16", f.amx_bf16},
              {"OS permission for AMX tile state", f.os_grants_amx}};
  }
  return {};
}

}  // namespace

absl::string_view KernelLevelName(KernelLevel level) {
  switch (level) {
    case KernelLevel::kPortable:
      return "portable";
    case KernelLevel::kAvx2:
      return "avx2";
    case KernelLevel::kAvx512:
      return "avx512";
    case KernelLevel::kAmx:
      return "amx";
  }
  return "unknown";
}

absl::StatusOr<KernelLevel> ParseKernelLevel(absl::string_view name) {
  for (KernelLevel level : kAllKernelLevels) {
    if (name == KernelLevelName(level)) return level;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown kernel level \"", name,
                   "\"; expected portable, avx2, avx512 or amx"));
}

const CpuFeatures& CpuFeatures::OfThisProcess() {
  static const CpuFeatures features = Detect();
  return features;
}

std::string CpuFeatures::MissingFor(KernelLevel level) const {
  std::vector<std::string> missing;
  for (KernelLevel needed : kAllKernelLevels) {
    if (static_cast<int>(needed) > static_cast<int>(level)) break;
    for (const auto& [name, present] : Requirements(*this, needed)) {
      if (!present) missing.push_back(name);
    }
  }
  return absl::StrJoin(missing, ", ");
}

bool CpuFeatures::Supports(KernelLevel level) const {
  return MissingFor(level).empty();
}

std::vector<KernelLevel> SupportedKernelLevels() {
  std::vector<KernelLevel> levels;
  for (KernelLevel level : kAllKernelLevels) {
    if (CpuFeatures::OfThisProcess().Supports(level)) levels.push_back(level);
  }
  return levels;
}

}  // namespace taaco::kernels
