#ifndef TAACO_COMMON_UTIL_WORKER_POOL_H_
#define TAACO_COMMON_UTIL_WORKER_POOL_H_

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace taaco {

// A fixed set of threads running scheduled closures in FIFO order. The
// thread count is the concurrency bound (e.g. LLM requests in flight). The
// destructor runs what is queued, then joins.
class WorkerPool {
 public:
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void Schedule(std::function<void()> work);
  int size() const { return static_cast<int>(threads_.size()); }

 private:
  void Run();

  absl::Mutex mutex_;
  std::deque<std::function<void()>> queue_ ABSL_GUARDED_BY(mutex_);
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_WORKER_POOL_H_
