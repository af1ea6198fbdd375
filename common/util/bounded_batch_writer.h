#ifndef TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_
#define TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <iterator>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace taaco {

// Hands items to one writer thread in batches, so that the callers that
// produce them (Predict, every audited call) never wait for storage: a
// push takes a lock and returns. The queue is bounded: a full one refuses
// the item, which the caller counts as dropped, so that a flood of
// producers cannot grow memory past `capacity` items (and the batch being
// written). Thread-safe.
template <typename T>
class BoundedBatchWriter {
 public:
  struct Options {
    size_t capacity = 8192;  // items queued at most
    size_t max_batch = 512;  // items per call of `write` at most
    // How long the oldest queued item waits for its batch to fill (fewer,
    // larger transactions); 0 writes at once. Counted from the item's
    // push, so that a slow write does not add a linger of its own: batches
    // stay at the rate times max(linger, write time).
    absl::Duration linger = absl::ZeroDuration();
    // Added to the writer thread's nice value: a positive one makes it
    // yield the CPU to the threads that produce the items (answering
    // calls), writing with what they leave; if that is too little, the
    // queue fills and items are refused rather than calls slowed.
    int nice = 0;
    // Written items kept (at most this many) for producers to refill, each
    // handed back by a TryPush: buffers allocated by a producer are then
    // reused rather than freed on the writer thread, which with glibc's
    // per-thread arenas takes the producers' arena locks, item by item.
    size_t spares = 0;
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
  // On success `item` becomes a spare to refill for the next push (a
  // written item, its buffers' capacity kept) or, if none is spare, T{}.
  bool TryPush(T& item) {
    absl::MutexLock lock(&mutex_);
    if (queue_.size() >= options_.capacity || stopping_) return false;
    if (queue_.empty()) oldest_pushed_ = absl::Now();
    queue_.push_back(std::move(item));
    ++pushed_;
    if (spares_.empty()) {
      item = T{};
    } else {
      item = std::move(spares_.back());
      spares_.pop_back();
    }
    return true;
  }

  // Blocks until every item pushed before the call has been written (the
  // writer stops lingering for it).
  void Flush() {
    absl::MutexLock lock(&mutex_);
    const uint64_t target = pushed_;
    ++flushes_waiting_;
    auto written = [this, target]() ABSL_SHARED_LOCKS_REQUIRED(mutex_) {
      return written_ >= target;
    };
    mutex_.Await(absl::Condition(&written));
    --flushes_waiting_;
  }

  size_t queued() const {
    absl::MutexLock lock(&mutex_);
    return queue_.size();
  }

 private:
  void Loop() {
    if (options_.nice != 0) {
      // Linux: a thread's own nice value, by its thread id.
      setpriority(
          PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)),
          getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid))) +
              options_.nice);
    }
    std::vector<T> batch;
    while (true) {
      {
        absl::MutexLock lock(&mutex_);
        auto ready = [this]() ABSL_SHARED_LOCKS_REQUIRED(mutex_) {
          return stopping_ || !queue_.empty();
        };
        mutex_.Await(absl::Condition(&ready));
        if (queue_.empty()) return;  // stopping, and nothing left
        if (options_.linger > absl::ZeroDuration()) {
          auto full = [this]() ABSL_SHARED_LOCKS_REQUIRED(mutex_) {
            return stopping_ || flushes_waiting_ > 0 ||
                   queue_.size() >= options_.max_batch;
          };
          mutex_.AwaitWithTimeout(
              absl::Condition(&full),
              oldest_pushed_ + options_.linger - absl::Now());
        }
        // Producers wait for this lock: a whole queue changes hands in a
        // swap, not item by item.
        batch.clear();
        if (queue_.size() <= options_.max_batch) {
          batch.swap(queue_);
        } else {
          batch.assign(
              std::make_move_iterator(queue_.begin()),
              std::make_move_iterator(queue_.begin() + options_.max_batch));
          queue_.erase(queue_.begin(), queue_.begin() + options_.max_batch);
          // What is left has waited its linger already.
          oldest_pushed_ = absl::InfinitePast();
        }
      }
      write_(batch);
      absl::MutexLock lock(&mutex_);
      written_ += batch.size();
      for (T& item : batch) {
        if (spares_.size() >= options_.spares) break;
        spares_.push_back(std::move(item));
      }
    }
  }

  const Options options_;
  const std::function<void(std::vector<T>&)> write_;
  mutable absl::Mutex mutex_;
  std::vector<T> queue_ ABSL_GUARDED_BY(mutex_);
  std::vector<T> spares_ ABSL_GUARDED_BY(mutex_);
  absl::Time oldest_pushed_ ABSL_GUARDED_BY(mutex_);  // of queue_.front()
  uint64_t pushed_ ABSL_GUARDED_BY(mutex_) = 0;
  uint64_t written_ ABSL_GUARDED_BY(mutex_) = 0;
  int flushes_waiting_ ABSL_GUARDED_BY(mutex_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread writer_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_BOUNDED_BATCH_WRITER_H_
