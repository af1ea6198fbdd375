#include "common/util/free_memory_trimmer.h"

#include <malloc.h>

namespace taaco {

FreeMemoryTrimmer::FreeMemoryTrimmer(absl::Duration period, size_t free_bytes)
    : task_(period, [free_bytes] {
        if (mallinfo2().fordblks > free_bytes) malloc_trim(0);
      }) {}

}  // namespace taaco
