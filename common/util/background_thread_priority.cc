#include "common/util/background_thread_priority.h"

#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace taaco {
namespace {

// The kernel's struct sched_attr (first version, 48 bytes); glibc 2.36
// declares neither it nor sched_setattr, and <linux/sched/types.h>
// clashes with <sched.h>.
struct SchedAttr {
  uint32_t size;
  uint32_t sched_policy;
  uint64_t sched_flags;
  int32_t sched_nice;
  uint32_t sched_priority;
  uint64_t sched_runtime;  // SCHED_OTHER: the slice, in nanoseconds
  uint64_t sched_deadline;
  uint64_t sched_period;
};

absl::Status Errno(const char* call) {
  return absl::InternalError(absl::StrCat(call, ": ", std::strerror(errno)));
}

}  // namespace

absl::Status LowerThisThreadsPriority(int nice_increment,
                                      absl::Duration slice) {
  const auto thread = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, thread);
  if (nice == -1 && errno != 0) return Errno("getpriority");
  const int lowered = std::min(19, nice + std::max(0, nice_increment));
  if (slice > absl::ZeroDuration()) {
    SchedAttr attr{};
    attr.size = sizeof(attr);
    attr.sched_policy = SCHED_OTHER;
    attr.sched_nice = lowered;
    attr.sched_runtime = static_cast<uint64_t>(
        std::clamp(absl::ToInt64Nanoseconds(slice), int64_t{100'000},
                   int64_t{100'000'000}));
    // Older kernels ignore the slice of a SCHED_OTHER thread and set the
    // nice value alone.
    if (syscall(SYS_sched_setattr, thread, &attr, 0) == 0) {
      return absl::OkStatus();
    }
  }
  if (setpriority(PRIO_PROCESS, thread, lowered) != 0) {
    return Errno("setpriority");
  }
  return absl::OkStatus();
}

}  // namespace taaco
