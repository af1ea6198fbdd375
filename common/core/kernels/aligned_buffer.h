#ifndef TAACO_COMMON_CORE_KERNELS_ALIGNED_BUFFER_H_
#define TAACO_COMMON_CORE_KERNELS_ALIGNED_BUFFER_H_

#include <cstddef>
#include <cstdlib>
#include <new>
#include <type_traits>

namespace taaco::kernels {

// Per-thread scratch larger than this (in floats, 1 MiB) is given back after
// the call that needed it: requests that large are rare, and each thread
// would otherwise keep its largest one for good.
inline constexpr size_t kKeptScratchFloats = size_t{1} << 18;

// Scratch memory for kernels: 64-byte aligned whatever the compiler flags
// (a cache line, and a whole AVX-512 vector), uninitialized, grown on
// demand. Kernels never rely on the alignment for correctness (they load
// and store unaligned); it only keeps rows off cache-line splits.
//
// After a call much larger than usual, `ShrinkTo` gives the memory back,
// so one oversized request does not pin its scratch for the thread's life.
template <typename T>
class AlignedBuffer {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  static constexpr size_t kAlignment = 64;

  AlignedBuffer() = default;
  ~AlignedBuffer() { std::free(data_); }
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;

  // At least `size` elements; the contents are lost when it grows.
  T* Fit(size_t size) {
    if (size > capacity_) {
      std::free(data_);
      const size_t bytes =
          (size * sizeof(T) + kAlignment - 1) / kAlignment * kAlignment;
      data_ = static_cast<T*>(std::aligned_alloc(kAlignment, bytes));
      if (data_ == nullptr) {
        capacity_ = 0;
        throw std::bad_alloc();
      }
      capacity_ = bytes / sizeof(T);
    }
    return data_;
  }
  // Frees the memory if it holds more than `size` elements.
  void ShrinkTo(size_t size) {
    if (capacity_ <= size) return;
    std::free(data_);
    data_ = nullptr;
    capacity_ = 0;
  }

  T* data() { return data_; }
  const T* data() const { return data_; }
  size_t capacity() const { return capacity_; }

 private:
  T* data_ = nullptr;
  size_t capacity_ = 0;
};

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_ALIGNED_BUFFER_H_
