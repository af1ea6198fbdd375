#include "common/util/free_memory_trimmer.h"

#include <malloc.h>

namespace taaco {

bool FreeMemoryTrimmer::TrimIfAbove(size_t free_bytes) {
  const struct mallinfo2 info = mallinfo2();
  if (info.fordblks <= free_bytes) return false;
  malloc_trim(0);
  return true;
}

FreeMemoryTrimmer::FreeMemoryTrimmer(absl::Duration period, size_t free_bytes)
    : thread_([this, period, free_bytes] {
        while (!stop_.WaitForNotificationWithTimeout(period)) {
          TrimIfAbove(free_bytes);
        }
      }) {}

FreeMemoryTrimmer::~FreeMemoryTrimmer() {
  stop_.Notify();
  thread_.join();
}

}  // namespace taaco
