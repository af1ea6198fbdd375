#include "services/feedback_ingest/retrain_scheduler.h"

#include <algorithm>
#include <vector>

#include "absl/time/clock.h"
#include "common/util/structured_log.h"

namespace taaco {

RetrainScheduler::RetrainScheduler(FeedbackStore* store, Trigger trigger,
                                   RetrainSchedulerOptions options)
    : store_(store), trigger_(std::move(trigger)), options_(options) {}

RetrainScheduler::~RetrainScheduler() {
  {
    absl::MutexLock lock(&mutex_);
    stopping_ = true;
  }
  if (thread_.joinable()) thread_.join();
}

absl::Status RetrainScheduler::Start() {
  absl::StatusOr<std::vector<FeedbackStore::PendingRetrain>> outbox =
      store_->PendingRetrains();
  if (!outbox.ok()) return outbox.status();
  {
    absl::MutexLock lock(&mutex_);
    const absl::Time now = absl::Now();
    for (const FeedbackStore::PendingRetrain& entry : *outbox) {
      pending_[entry.user_id] = {entry.generation, now - options_.max_delay,
                                 now, now, options_.initial_retry};
    }
  }
  if (!outbox->empty()) {
    Log(LogLevel::kInfo, "retrain_outbox_loaded",
        {{"users", std::to_string(outbox->size())}});
  }
  thread_ = std::thread([this] { Loop(); });
  return absl::OkStatus();
}

void RetrainScheduler::Notify(const std::string& user_id, int64_t generation) {
  absl::MutexLock lock(&mutex_);
  const absl::Time now = absl::Now();
  auto [it, inserted] = pending_.try_emplace(
      user_id, Pending{generation, now, now, now, options_.initial_retry});
  if (!inserted) {
    it->second.generation = std::max(it->second.generation, generation);
    it->second.last_change = now;
  }
}

void RetrainScheduler::Loop() {
  while (true) {
    std::vector<std::pair<std::string, int64_t>> due;
    {
      absl::MutexLock lock(&mutex_);
      mutex_.AwaitWithTimeout(absl::Condition(&stopping_),
                              absl::Milliseconds(50));
      if (stopping_) return;
      const absl::Time now = absl::Now();
      for (const auto& [user, entry] : pending_) {
        const bool settled = now - entry.last_change >= options_.quiet_period ||
                             now - entry.first_change >= options_.max_delay;
        if (settled && now >= entry.not_before)
          due.emplace_back(user, entry.generation);
      }
    }
    for (const auto& [user, generation] : due) {
      const absl::Status status = trigger_(user);
      absl::MutexLock lock(&mutex_);
      auto it = pending_.find(user);
      if (it == pending_.end()) continue;
      if (status.ok()) {
        // Clear the outbox only up to what this request covered.
        if (absl::Status cleared = store_->CompleteRetrain(user, generation);
            !cleared.ok()) {
          Log(LogLevel::kWarning, "retrain_outbox_clear_failed",
              {{"user_id", user}, {"error", std::string(cleared.message())}});
        }
        if (it->second.generation <= generation) {
          pending_.erase(it);
        } else {
          it->second.first_change = it->second.last_change;
          it->second.backoff = options_.initial_retry;
        }
      } else {
        Pending& entry = it->second;
        entry.not_before = absl::Now() + entry.backoff;
        entry.backoff = std::min(options_.max_retry, entry.backoff * 2);
        Log(LogLevel::kWarning, "retrain_request_failed",
            {{"user_id", user},
             {"error", std::string(status.message())},
             {"retry_in_ms",
              std::to_string(absl::ToInt64Milliseconds(entry.backoff))}});
      }
    }
  }
}

}  // namespace taaco
