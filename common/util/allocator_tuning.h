#ifndef TAACO_COMMON_UTIL_ALLOCATOR_TUNING_H_
#define TAACO_COMMON_UTIL_ALLOCATOR_TUNING_H_

namespace taaco {

// Training allocates and frees the same few-hundred-KB matrices thousands of
// times; with glibc's defaults each becomes an mmap/munmap pair and a page
// fault storm (measured: training 1.9x slower). Raising the thresholds keeps
// them on the heap. Process-wide, so only binaries call it, first in main.
void TuneAllocatorForTraining();

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_ALLOCATOR_TUNING_H_
