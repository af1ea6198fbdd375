#ifndef TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_
#define TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace taaco {

// Hands items to one writer thread in batches, so that the callers that
// produce them (Predict, every audited call) never wait for storage: a
// push takes a lock and returns. The queue is bounded: a full one refuses
// the item, which the caller counts as dropped, so that a flood of
// producers cannot grow memory past `capacity` items. Thread-safe.
template <typename T>
class BoundedBatchWriter {
 public:
  struct Options {
    size_t capacity = 8192;  // items queued at most
    size_t max_batch = 512;  // items per call of `write` at most
  };
  // `write` runs on the writer thread with each batch, oldest first; it
  // reports failures itself (the items are gone either way).
  BoundedBatchWriter(Options options,
                     std::function<void(std::vector<T>& batch)> write)
      : options_(options), write_(std::move(write)) {
    writer_ = std::thread([this] { Loop(); });
  }
  // Writes what is queued, then stops.
  ~BoundedBatchWriter() {
    {
      absl::MutexLock lock(&mutex_);
      stopping_ = true;
    }
    writer_.join();
  }
  BoundedBatchWriter(const BoundedBatchWriter&) = delete;
  BoundedBatchWriter& operator=(const BoundedBatchWriter&) = delete;

  // Queues `item`; false (and `item` untouched) when the queue is full.
  bool TryPush(T& item) {
    absl::MutexLock lock(&mutex_);
    if (queue_.size() >= options_.capacity || stopping_) return false;
    queue_.push_back(std::move(item));
    ++pushed_;
    return true;
  }

  // Blocks until every item pushed before the call has been written.
  void Flush() {
    absl::MutexLock lock(&mutex_);
    const uint64_t target = pushed_;
    auto written = [this, target]() ABSL_SHARED_LOCKS_REQUIRED(mutex_) {
      return written_ >= target;
    };
    mutex_.Await(absl::Condition(&written));
  }

  size_t queued() const {
    absl::MutexLock lock(&mutex_);
    return queue_.size();
  }

 private:
  void Loop() {
    std::vector<T> batch;
    while (true) {
      {
        absl::MutexLock lock(&mutex_);
        auto ready = [this]() ABSL_SHARED_LOCKS_REQUIRED(mutex_) {
          return stopping_ || !queue_.empty();
        };
        mutex_.Await(absl::Condition(&ready));
        if (queue_.empty()) return;  // stopping, and nothing left
        const size_t n = std::min(queue_.size(), options_.max_batch);
        batch.clear();
        batch.reserve(n);
        for (size_t i = 0; i < n; ++i) {
          batch.push_back(std::move(queue_.front()));
          queue_.pop_front();
        }
      }
      write_(batch);
      absl::MutexLock lock(&mutex_);
      written_ += batch.size();
    }
  }

  const Options options_;
  const std::function<void(std::vector<T>&)> write_;
  mutable absl::Mutex mutex_;
  std::deque<T> queue_ ABSL_GUARDED_BY(mutex_);
  uint64_t pushed_ ABSL_GUARDED_BY(mutex_) = 0;
  uint64_t written_ ABSL_GUARDED_BY(mutex_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread writer_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_
