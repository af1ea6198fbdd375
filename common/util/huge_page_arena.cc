#include "common/util/huge_page_arena.h"

#include <sys/mman.h>

#include <cstdint>
#include <new>

namespace taaco {

HugePageArena& HugePageArena::Global() {
  static HugePageArena* arena = new HugePageArena();  // never destroyed
  return *arena;
}

HugePageArena::~HugePageArena() {
  absl::MutexLock lock(&mutex_);
  for (auto [start, bytes] : regions_) munmap(start, bytes);
}

char* HugePageArena::MapRegion(size_t bytes) {
  // Over-map by one region to cut out a 2 MiB-aligned range: only aligned
  // ranges can be backed by huge pages.
  const size_t mapped = bytes + kRegionBytes;
  void* raw = mmap(nullptr, mapped, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  char* start = static_cast<char*>(raw);
  const uintptr_t address = reinterpret_cast<uintptr_t>(start);
  char* aligned =
      start + ((kRegionBytes - address % kRegionBytes) % kRegionBytes);
  if (aligned > start) munmap(start, aligned - start);
  char* end = aligned + bytes;
  if (start + mapped > end) munmap(end, start + mapped - end);
  // Without THP support this fails and the region keeps small pages.
  madvise(aligned, bytes, MADV_HUGEPAGE);
  regions_.emplace_back(aligned, bytes);
  return aligned;
}

void* HugePageArena::Allocate(size_t bytes) {
  const size_t size = Rounded(std::max<size_t>(bytes, 1));
  absl::MutexLock lock(&mutex_);
  if (auto it = free_.find(size); it != free_.end() && !it->second.empty()) {
    void* block = it->second.back();
    it->second.pop_back();
    return block;
  }
  if (size > kRegionBytes) {
    return MapRegion((size + kRegionBytes - 1) / kRegionBytes * kRegionBytes);
  }
  if (left_ < size) {
    // The rest of the current region stays unused (sizes repeat, so it is
    // small next to what the regions hold).
    cursor_ = MapRegion(kRegionBytes);
    left_ = kRegionBytes;
  }
  void* block = cursor_;
  cursor_ += size;
  left_ -= size;
  return block;
}

void HugePageArena::Free(void* block, size_t bytes) {
  if (block == nullptr) return;
  const size_t size = Rounded(std::max<size_t>(bytes, 1));
  absl::MutexLock lock(&mutex_);
  free_[size].push_back(block);
}

size_t HugePageArena::mapped_bytes() const {
  absl::MutexLock lock(&mutex_);
  size_t total = 0;
  for (const auto& region : regions_) total += region.second;
  return total;
}

}  // namespace taaco
