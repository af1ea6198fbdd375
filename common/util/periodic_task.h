#ifndef TAACO_COMMON_UTIL_PERIODIC_TASK_H_
#define TAACO_COMMON_UTIL_PERIODIC_TASK_H_

#include <functional>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace taaco {

// Runs `work` on a thread of its own every `interval` (first after one
// interval) until destroyed; the destructor waits for a run in progress.
// For background upkeep such as retention expiry.
class PeriodicTask {
 public:
  PeriodicTask(absl::Duration interval, std::function<void()> work);
  ~PeriodicTask();
  PeriodicTask(const PeriodicTask&) = delete;
  PeriodicTask& operator=(const PeriodicTask&) = delete;

 private:
  void Loop();

  const absl::Duration interval_;
  const std::function<void()> work_;
  absl::Mutex mutex_;
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread thread_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_PERIODIC_TASK_H_
