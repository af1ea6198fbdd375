#ifndef TAACO_COMMON_UTIL_BACKGROUND_THREAD_PRIORITY_H_
#define TAACO_COMMON_UTIL_BACKGROUND_THREAD_PRIORITY_H_

#include "absl/status/status.h"
#include "absl/time/time.h"

namespace taaco {

// Makes the calling thread yield the CPU to the service's other threads:
// its nice value rises by `nice_increment` (at most to 19), and, where the
// kernel schedules by EEVDF (Linux 6.12 and later), its time slice becomes
// `slice` (0.1 to 100 ms; zero keeps the kernel's). A niced thread still
// holds a core for a whole default slice (some milliseconds) each time it
// runs, and the threads answering calls wait behind it; a short slice
// hands the core back within it. Kernels without per-thread slices keep
// the nice value only. Linux only.
absl::Status LowerThisThreadsPriority(int nice_increment, absl::Duration slice);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_BACKGROUND_THREAD_PRIORITY_H_
