#include "common/util/allocator_tuning.h"

#include <malloc.h>

namespace taaco {

void TuneAllocatorForTraining() {
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
}

}  // namespace taaco
