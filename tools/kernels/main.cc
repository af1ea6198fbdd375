// taaco-kernels: which kernel level this process would use on this CPU,
// and every level the CPU supports (one per line with --list), e.g. for
// running the tests at each level in turn.
#include <cstdio>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/core/kernels/kernels.h"

ABSL_FLAG(bool, list, false,
          "Print the supported levels, one per line, slowest first");

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  if (absl::GetFlag(FLAGS_list)) {
    for (taaco::kernels::KernelLevel level :
         taaco::kernels::SupportedKernelLevels()) {
      std::printf("%s\n",
                  std::string(taaco::kernels::KernelLevelName(level)).c_str());
    }
    return 0;
  }
  const absl::StatusOr<taaco::kernels::KernelLevel> level =
      taaco::kernels::InitKernels();
  if (!level.ok()) {
    std::fprintf(stderr, "taaco-kernels: %s\n",
                 std::string(level.status().message()).c_str());
    return 2;
  }
  std::printf("%s\n", taaco::kernels::DescribeKernelChoice().c_str());
  return 0;
}
