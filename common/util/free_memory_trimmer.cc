#include "common/util/free_memory_trimmer.h"

#include <malloc.h>

namespace taaco {
namespace {

void TrimIfAbove(size_t free_bytes) {
  if (mallinfo2().fordblks > free_bytes) malloc_trim(0);
}

}  // namespace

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
