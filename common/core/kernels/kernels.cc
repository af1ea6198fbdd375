#include "common/core/kernels/kernels.h"

#include <cstdio>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace taaco::kernels {
namespace {

const Kernels& TableOf(KernelLevel level) {
  switch (level) {
    case KernelLevel::kPortable:
      break;
#if defined(__x86_64__)
    case KernelLevel::kAvx2:
      return Avx2Kernels();
    case KernelLevel::kAvx512:
      return Avx512Kernels();
    case KernelLevel::kAmx:
      return AmxKernels();
#else
    default:
      break;
#endif
  }
  return PortableKernels();
}

struct Choice {
  absl::StatusOr<KernelLevel> level;
  bool forced = false;
};

Choice ChooseFromEnvironment() {
  const char* requested = std::getenv(kKernelLevelVariable);
  if (requested == nullptr || *requested == '\0') {
    return {SupportedKernelLevels().back(), false};
  }
  absl::StatusOr<KernelLevel> level = ParseKernelLevel(requested);
  if (!level.ok()) {
    return {absl::InvalidArgumentError(absl::StrCat(
                kKernelLevelVariable, ": ", level.status().message())),
            true};
  }
  if (const std::string missing =
          CpuFeatures::OfThisProcess().MissingFor(*level);
      !missing.empty()) {
    return {absl::FailedPreconditionError(absl::StrCat(
                kKernelLevelVariable, "=", requested,
                ": this CPU cannot run that level (missing: ", missing, ")")),
            true};
  }
  return {*level, true};
}

const Choice& TheChoice() {
  static const Choice choice = ChooseFromEnvironment();
  return choice;
}

}  // namespace

absl::StatusOr<KernelLevel> InitKernels() { return TheChoice().level; }

const Kernels& ActiveKernels() {
  static const Kernels& active = [] () -> const Kernels& {
    const absl::StatusOr<KernelLevel>& level = TheChoice().level;
    if (!level.ok()) {
      std::fprintf(stderr, "fatal: %s\n",
                   std::string(level.status().message()).c_str());
      std::abort();
    }
    return TableOf(*level);
  }();
  return active;
}

absl::StatusOr<const Kernels*> KernelsFor(KernelLevel level) {
  if (const std::string missing =
          CpuFeatures::OfThisProcess().MissingFor(level);
      !missing.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("this CPU cannot run the ", KernelLevelName(level),
                     " kernels (missing: ", missing, ")"));
  }
  return &TableOf(level);
}

std::string DescribeKernelChoice() {
  std::vector<std::string> supported;
  for (KernelLevel level : SupportedKernelLevels()) {
    supported.emplace_back(KernelLevelName(level));
  }
  const Choice& choice = TheChoice();
  if (!choice.level.ok()) return std::string(choice.level.status().message());
  return absl::StrCat(KernelLevelName(*choice.level),
                      choice.forced ? " (forced by " : " (fastest supported",
                      choice.forced ? kKernelLevelVariable : "",
                      choice.forced ? ")" : ")",
                      "; supported: ", absl::StrJoin(supported, ", "));
}

}  // namespace taaco::kernels
