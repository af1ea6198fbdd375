#ifndef TAACO_COMMON_UTIL_HUGE_PAGE_ARENA_H_
#define TAACO_COMMON_UTIL_HUGE_PAGE_ARENA_H_

#include <cstddef>
#include <memory>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"

namespace taaco {

// Memory for long-lived buffers that are read often and in bulk, such as
// the packed weights of thousands of served models. It is carved from
// 2 MiB-aligned regions advised as transparent huge pages: one TLB entry
// then covers 2 MiB of weights instead of 4 KiB, and the kernel's page
// monitoring touches 512 times fewer page-table entries. Blocks are reused
// for requests of the same rounded size; regions are never unmapped
// (models come and go, their sizes repeat).
class HugePageArena {
 public:
  static constexpr size_t kRegionBytes = size_t{2} << 20;
  static constexpr size_t kGranule = 4096;  // block sizes round up to this

  // The process-wide arena.
  static HugePageArena& Global();

  HugePageArena() = default;
  ~HugePageArena();
  HugePageArena(const HugePageArena&) = delete;
  HugePageArena& operator=(const HugePageArena&) = delete;

  // At least `bytes` bytes, 4 KiB-aligned; throws std::bad_alloc when the
  // system has no memory left.
  void* Allocate(size_t bytes);
  // `bytes` as passed to Allocate.
  void Free(void* block, size_t bytes);

  // Bytes mapped so far (regions), for tests and logs.
  size_t mapped_bytes() const;

 private:
  static size_t Rounded(size_t bytes) {
    return (bytes + kGranule - 1) / kGranule * kGranule;
  }
  char* MapRegion(size_t bytes) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  mutable absl::Mutex mutex_;
  std::vector<std::pair<char*, size_t>> regions_ ABSL_GUARDED_BY(mutex_);
  char* cursor_ ABSL_GUARDED_BY(mutex_) = nullptr;  // in the newest region
  size_t left_ ABSL_GUARDED_BY(mutex_) = 0;
  absl::flat_hash_map<size_t, std::vector<void*>> free_ ABSL_GUARDED_BY(mutex_);
};

// An array of T in the global HugePageArena, freed with its owner.
template <typename T>
class HugePageArray {
 public:
  HugePageArray() = default;
  explicit HugePageArray(size_t size)
      : data_(static_cast<T*>(
            HugePageArena::Global().Allocate(size * sizeof(T)))),
        size_(size) {
    std::uninitialized_value_construct_n(data_, size_);
  }
  ~HugePageArray() { Release(); }
  HugePageArray(HugePageArray&& other) noexcept
      : data_(other.data_), size_(other.size_) {
    other.data_ = nullptr;
    other.size_ = 0;
  }
  HugePageArray& operator=(HugePageArray&& other) noexcept {
    if (this != &other) {
      Release();
      data_ = other.data_;
      size_ = other.size_;
      other.data_ = nullptr;
      other.size_ = 0;
    }
    return *this;
  }

  T* data() { return data_; }
  const T* data() const { return data_; }
  size_t size() const { return size_; }
  T& operator[](size_t i) { return data_[i]; }

 private:
  void Release() {
    if (data_ == nullptr) return;
    std::destroy_n(data_, size_);
    HugePageArena::Global().Free(data_, size_ * sizeof(T));
    data_ = nullptr;
  }
  T* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_HUGE_PAGE_ARENA_H_
