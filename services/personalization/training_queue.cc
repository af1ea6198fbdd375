#include "services/personalization/training_queue.h"

#include "absl/strings/str_replace.h"
#include "absl/time/clock.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"

namespace taaco {

TrainingQueue::TrainingQueue(TrainFn train, Options options)
    : train_(std::move(train)),
      options_(options),
      pool_(std::max(1, options.threads)) {
  if (options_.retry_poll_interval > absl::ZeroDuration()) {
    retry_thread_ = std::thread([this] { RetryLoop(); });
  }
}

TrainingQueue::~TrainingQueue() {
  {
    absl::MutexLock lock(&mutex_);
    stopping_ = true;
  }
  if (retry_thread_.joinable()) retry_thread_.join();
}

void TrainingQueue::EnqueueLocked(const std::string& user_id,
                                  UserState& state) {
  state.queued = true;
  state.retry_at.reset();
  state.settle_at.reset();
  ++busy_;
  pool_.Schedule([this, user_id] { Run(user_id); });
}

std::shared_ptr<TrainingQueue::Waiter> TrainingQueue::Schedule(
    const std::string& user_id) {
  auto waiter = std::make_shared<Waiter>();
  absl::MutexLock lock(&mutex_);
  UserState& state = users_[user_id];
  state.waiting.push_back(waiter);
  // New feedback trains warm, and its run decides on settling anew.
  state.settle = false;
  state.settle_at.reset();
  if (state.running) {
    state.rerun = true;
  } else if (!state.queued) {
    state.backoff = options_.initial_retry;
    EnqueueLocked(user_id, state);
  }
  return waiter;
}

bool TrainingQueue::InProgress(const std::string& user_id) const {
  absl::MutexLock lock(&mutex_);
  auto it = users_.find(user_id);
  return it != users_.end() && (it->second.queued || it->second.running);
}

void TrainingQueue::NoteDeletion(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  failures_.Erase(user_id);
  auto it = users_.find(user_id);
  if (it == users_.end()) return;
  UserState& state = it->second;
  state.deleted = true;
  // A retry of a failed run is dropped (the next Schedule starts anew). A
  // queued run or rerun stays: it starts after the deletion and reads the
  // feedback as it is then, and callers wait for it.
  state.retry_at.reset();
  state.settle_at.reset();
  if (!state.running && !state.queued) users_.erase(it);
}

std::optional<TrainingQueue::Failure> TrainingQueue::LastFailure(
    const std::string& user_id) const {
  absl::MutexLock lock(&mutex_);
  if (const Failure* failure = failures_.Find(user_id)) return *failure;
  return std::nullopt;
}

void TrainingQueue::Run(const std::string& user_id) {
  std::vector<std::shared_ptr<Waiter>> served;
  bool settle = false;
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
      state.queued = false;
      --busy_;
      return;
    }
    state.queued = false;
    state.running = true;
    state.rerun = false;
    state.deleted = false;
    settle = state.settle;
    state.settle = false;
    served.swap(state.waiting);
  }
  const std::function<bool()> still_wanted = [this, &user_id] {
    absl::MutexLock lock(&mutex_);
    auto it = users_.find(user_id);
    return it != users_.end() && !it->second.deleted;
  };
  const absl::StatusOr<TrainingOutcome> result =
      train_(user_id, still_wanted, settle);
  RecordOutcome(user_id, result);
  // After the bookkeeping, so that a waiter sees the failure in
  // LastFailure and the retry scheduled.
  for (const std::shared_ptr<Waiter>& waiter : served) {
    waiter->result_ = result;
    waiter->done_.Notify();
  }
}

void TrainingQueue::RecordOutcome(
    const std::string& user_id, const absl::StatusOr<TrainingOutcome>& result) {
  absl::MutexLock lock(&mutex_);
  UserState& state = users_[user_id];
  state.running = false;
  --busy_;
  if (result.ok()) {
    failures_.Erase(user_id);
  } else if (!state.deleted) {
    Failure* failure = failures_.Find(user_id);
    const int attempts = failure != nullptr ? failure->attempts + 1 : 1;
    failures_.Put(user_id, {std::string(result.status().message()), absl::Now(),
                            attempts});
  }
  if (state.rerun) {
    state.backoff = options_.initial_retry;
    EnqueueLocked(user_id, state);
  } else if (!result.ok() && !state.deleted) {
    const bool unavailable =
        result.status().code() == absl::StatusCode::kUnavailable;
    state.retry_at =
        options_.clock->Now() + absl::ToChronoNanoseconds(state.backoff);
    Log(unavailable ? LogLevel::kWarning : LogLevel::kError,
        unavailable ? "training_deferred" : "training_failed",
        {{"user", LoggedUserId(user_id)},
         // Trainings' errors may name the user (they go back to the
         // caller that way); the log names them only by pseudonym.
         {"error", absl::StrReplaceAll(result.status().message(),
                                       {{user_id, LoggedUserId(user_id)}})},
         {"retry_in_ms",
          std::to_string(absl::ToInt64Milliseconds(state.backoff))}});
    state.backoff =
        std::min(unavailable ? options_.max_retry : options_.max_failure_retry,
                 state.backoff * 2);
  } else if (result.ok() && result->warm_started && !state.deleted &&
             options_.settle_after > absl::ZeroDuration()) {
    state.settle_at = options_.clock->Now() +
                      absl::ToChronoNanoseconds(options_.settle_after);
  } else {
    users_.erase(user_id);
  }
}

void TrainingQueue::StartDueRetries() {
  absl::MutexLock lock(&mutex_);
  const MonotonicClock::TimePoint now = options_.clock->Now();
  for (auto& [user_id, state] : users_) {
    if (!state.queued && !state.running && state.retry_at.has_value() &&
        *state.retry_at <= now) {
      EnqueueLocked(user_id, state);
    }
  }
  // One settling run at a time, and only into an idle queue.
  if (busy_ > 0) return;
  for (auto& [user_id, state] : users_) {
    if (!state.queued && !state.running && state.settle_at.has_value() &&
        *state.settle_at <= now) {
      state.settle = true;
      EnqueueLocked(user_id, state);
      return;
    }
  }
}

void TrainingQueue::RetryLoop() {
  absl::MutexLock lock(&mutex_);
  while (!stopping_) {
    mutex_.AwaitWithTimeout(absl::Condition(&stopping_),
                            options_.retry_poll_interval);
    if (stopping_) break;
    mutex_.Unlock();
    StartDueRetries();
    mutex_.Lock();
  }
}

}  // namespace taaco
