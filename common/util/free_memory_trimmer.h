#ifndef TAACO_COMMON_UTIL_FREE_MEMORY_TRIMMER_H_
#define TAACO_COMMON_UTIL_FREE_MEMORY_TRIMMER_H_

#include <cstddef>

#include "absl/time/time.h"
#include "common/util/periodic_task.h"

namespace taaco {

// Hands memory the process freed back to the system: every `period`, if
// the allocator holds more than `free_bytes` freed but unreturned (after a
// large request was refused, a big import parsed and dropped), it trims
// (glibc malloc_trim). Without it, resident memory stays at its high-water
// mark, and each hostile request leaves its size behind. Runs on a thread
// of its own until destroyed.
class FreeMemoryTrimmer {
 public:
  FreeMemoryTrimmer(absl::Duration period, size_t free_bytes);

 private:
  PeriodicTask task_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_FREE_MEMORY_TRIMMER_H_
