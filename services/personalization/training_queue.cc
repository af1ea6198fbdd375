#include "services/personalization/training_queue.h"

#include "absl/time/clock.h"
#include "common/util/structured_log.h"

namespace taaco {

TrainingQueue::TrainingQueue(TrainFn train, int threads,
                             absl::Duration initial_retry,
                             absl::Duration max_retry)
    : train_(std::move(train)),
      initial_retry_(initial_retry),
      max_retry_(max_retry),
      pool_(std::max(1, threads)) {
  retry_thread_ = std::thread([this] { RetryLoop(); });
}

TrainingQueue::~TrainingQueue() {
  {
    absl::MutexLock lock(&mutex_);
    stopping_ = true;
  }
  retry_thread_.join();
}

void TrainingQueue::EnqueueLocked(const std::string& user_id,
                                  UserState& state) {
  state.queued = true;
  state.retry_at = absl::InfiniteFuture();
  pool_.Schedule([this, user_id] { Run(user_id); });
}

std::shared_ptr<TrainingQueue::Waiter> TrainingQueue::Schedule(
    const std::string& user_id) {
  auto waiter = std::make_shared<Waiter>();
  absl::MutexLock lock(&mutex_);
  UserState& state = users_[user_id];
  state.waiting.push_back(waiter);
  if (state.running) {
    state.rerun = true;
  } else if (!state.queued) {
    state.backoff = initial_retry_;
    EnqueueLocked(user_id, state);
  }
  return waiter;
}

bool TrainingQueue::InProgress(const std::string& user_id) const {
  absl::MutexLock lock(&mutex_);
  auto it = users_.find(user_id);
  return it != users_.end() && (it->second.queued || it->second.running);
}

void TrainingQueue::Run(const std::string& user_id) {
  std::vector<std::shared_ptr<Waiter>> served;
  {
    absl::MutexLock lock(&mutex_);
    UserState& state = users_[user_id];
    if (stopping_) {
      // Shutting down: do not start hour-long queues of work.
      for (const std::shared_ptr<Waiter>& waiter : state.waiting) {
        waiter->result_ =
            absl::UnavailableError("personalization is shutting down");
        waiter->done_.Notify();
      }
      state.waiting.clear();
      return;
    }
    state.queued = false;
    state.running = true;
    state.rerun = false;
    served.swap(state.waiting);
  }
  const absl::StatusOr<v1::TrainResponse> result = train_(user_id);
  for (const std::shared_ptr<Waiter>& waiter : served) {
    waiter->result_ = result;
    waiter->done_.Notify();
  }
  absl::MutexLock lock(&mutex_);
  UserState& state = users_[user_id];
  state.running = false;
  if (state.rerun) {
    state.backoff = initial_retry_;
    EnqueueLocked(user_id, state);
  } else if (!result.ok() &&
             result.status().code() == absl::StatusCode::kUnavailable) {
    state.retry_at = absl::Now() + state.backoff;
    Log(LogLevel::kWarning, "training_deferred",
        {{"user_id", user_id},
         {"error", std::string(result.status().message())},
         {"retry_in_ms",
          std::to_string(absl::ToInt64Milliseconds(state.backoff))}});
    state.backoff = std::min(max_retry_, state.backoff * 2);
  } else {
    users_.erase(user_id);
  }
}

void TrainingQueue::RetryLoop() {
  absl::MutexLock lock(&mutex_);
  while (!stopping_) {
    mutex_.AwaitWithTimeout(absl::Condition(&stopping_),
                            absl::Milliseconds(100));
    const absl::Time now = absl::Now();
    for (auto& [user_id, state] : users_) {
      if (!state.queued && !state.running && state.retry_at <= now) {
        EnqueueLocked(user_id, state);
      }
    }
  }
}

}  // namespace taaco
