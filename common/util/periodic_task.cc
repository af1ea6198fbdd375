#include "common/util/periodic_task.h"

namespace taaco {

PeriodicTask::PeriodicTask(absl::Duration interval, std::function<void()> work)
    : interval_(interval), work_(std::move(work)) {
  thread_ = std::thread([this] { Loop(); });
}

PeriodicTask::~PeriodicTask() {
  {
    absl::MutexLock lock(&mutex_);
    stopping_ = true;
  }
  thread_.join();
}

void PeriodicTask::Loop() {
  absl::MutexLock lock(&mutex_);
  while (!mutex_.AwaitWithTimeout(
      absl::Condition(
          +[](bool* stopping) { return *stopping; }, &stopping_),
      interval_)) {
    mutex_.Unlock();
    work_();
    mutex_.Lock();
  }
}

}  // namespace taaco
