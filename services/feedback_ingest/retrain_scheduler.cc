#include "services/feedback_ingest/retrain_scheduler.h"

#include <algorithm>
#include <vector>

#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"

namespace taaco {
namespace {

MonotonicClock::Duration ToClock(absl::Duration duration) {
  return std::chrono::duration_cast<MonotonicClock::Duration>(
      absl::ToChronoNanoseconds(duration));
}

}  // namespace

RetrainScheduler::RetrainScheduler(FeedbackStore* store, Trigger trigger,
                                   RetrainSchedulerOptions options)
    : store_(store),
      trigger_(std::move(trigger)),
      options_(options),
      senders_(std::make_unique<WorkerPool>(std::max(1, options.concurrency))) {
}

RetrainScheduler::~RetrainScheduler() {
  {
    absl::MutexLock lock(&mutex_);
    stopping_ = true;
  }
  if (thread_.joinable()) thread_.join();
  senders_.reset();  // finishes the sends in progress
}

absl::Status RetrainScheduler::Start() {
  if (absl::Status s = ScanOutbox(); !s.ok()) return s;
  if (options_.poll_interval > absl::ZeroDuration()) {
    thread_ = std::thread([this] { Loop(); });
  }
  return absl::OkStatus();
}

absl::Status RetrainScheduler::ScanOutbox() {
  absl::StatusOr<std::vector<FeedbackStore::PendingRetrain>> outbox =
      store_->PendingRetrains();
  if (!outbox.ok()) return outbox.status();
  int added = 0;
  {
    absl::MutexLock lock(&mutex_);
    const TimePoint now = options_.clock->Now();
    for (const FeedbackStore::PendingRetrain& entry : *outbox) {
      auto [it, inserted] = pending_.try_emplace(entry.user_id);
      Pending& pending = it->second;
      pending.generation = std::max(pending.generation, entry.generation);
      if (!inserted) continue;
      ++added;
      pending.first_change = now - ToClock(options_.max_delay);
      pending.last_change = now;
      pending.not_before = now;
      pending.backoff = options_.initial_retry;
    }
  }
  if (added > 0) {
    Log(LogLevel::kInfo, "retrain_outbox_loaded",
        {{"users", std::to_string(added)}});
  }
  return absl::OkStatus();
}

void RetrainScheduler::Notify(const std::string& user_id, int64_t generation) {
  absl::MutexLock lock(&mutex_);
  const TimePoint now = options_.clock->Now();
  auto [it, inserted] = pending_.try_emplace(user_id);
  Pending& pending = it->second;
  if (inserted) {
    pending.first_change = now;
    pending.not_before = now;
    pending.backoff = options_.initial_retry;
  }
  pending.generation = std::max(pending.generation, generation);
  pending.last_change = now;
}

size_t RetrainScheduler::pending() const {
  absl::MutexLock lock(&mutex_);
  return pending_.size();
}

void RetrainScheduler::AwaitNoneInFlight() const {
  absl::MutexLock lock(&mutex_);
  mutex_.Await(absl::Condition(
      +[](const int* in_flight) { return *in_flight == 0; }, &in_flight_));
}

void RetrainScheduler::DispatchDue() {
  std::vector<std::pair<std::string, int64_t>> due;
  {
    absl::MutexLock lock(&mutex_);
    if (stopping_) return;
    const TimePoint now = options_.clock->Now();
    for (auto& [user, entry] : pending_) {
      if (entry.in_flight) continue;
      const bool settled =
          now - entry.last_change >= ToClock(options_.quiet_period) ||
          now - entry.first_change >= ToClock(options_.max_delay);
      if (settled && now >= entry.not_before) {
        entry.in_flight = true;
        ++in_flight_;
        due.emplace_back(user, entry.generation);
      }
    }
  }
  for (auto& entry : due) {
    senders_->Schedule([this, user = std::move(entry.first),
                        generation = entry.second] { Send(user, generation); });
  }
}

void RetrainScheduler::Send(const std::string& user, int64_t generation) {
  absl::StatusOr<FeedbackStore::RetrainClaim> claim =
      store_->ClaimRetrain(user);
  absl::Status status = claim.status();
  if (claim.ok() && claim->claimed && claim->generation.has_value()) {
    generation = std::max(generation, *claim->generation);
    status = trigger_(user);
  }
  if (claim.ok() && claim->claimed) {
    if (status.ok() && claim->generation.has_value()) {
      // The model now covers everything up to `generation`: clear the
      // outbox that far, and no further (a change made meanwhile stays).
      if (absl::Status cleared = store_->CompleteRetrain(user, generation);
          !cleared.ok()) {
        Log(LogLevel::kWarning, "retrain_outbox_clear_failed",
            {{"user", LoggedUserId(user)},
             {"error", std::string(cleared.message())}});
      }
    }
    (void)store_->ReleaseRetrain(user);
  }
  absl::MutexLock lock(&mutex_);
  --in_flight_;
  auto it = pending_.find(user);
  if (it == pending_.end()) return;
  Pending& entry = it->second;
  entry.in_flight = false;
  if (claim.ok() && !claim->claimed) {
    // Another replica is sending it; look again after a while, in case
    // that replica dies before it is done.
    entry.not_before = options_.clock->Now() + ToClock(options_.max_retry);
    return;
  }
  if (status.ok()) {
    // Sent (or nothing was pending any more: sent by another replica).
    if (entry.generation <= generation) {
      pending_.erase(it);
    } else {
      entry.first_change = entry.last_change;
      entry.backoff = options_.initial_retry;
    }
    return;
  }
  entry.not_before = options_.clock->Now() + ToClock(entry.backoff);
  Log(LogLevel::kWarning, "retrain_failed",
      {{"user", LoggedUserId(user)},
       {"error", std::string(status.message())},
       {"retry_in_ms",
        std::to_string(absl::ToInt64Milliseconds(entry.backoff))}});
  entry.backoff = std::min(options_.max_retry, entry.backoff * 2);
}

void RetrainScheduler::Loop() {
  TimePoint last_scan = options_.clock->Now();
  while (true) {
    {
      absl::MutexLock lock(&mutex_);
      mutex_.AwaitWithTimeout(absl::Condition(&stopping_),
                              options_.poll_interval);
      if (stopping_) return;
    }
    if (options_.outbox_scan_interval > absl::ZeroDuration() &&
        options_.clock->Now() - last_scan >=
            ToClock(options_.outbox_scan_interval)) {
      last_scan = options_.clock->Now();
      if (absl::Status s = ScanOutbox(); !s.ok()) {
        Log(LogLevel::kWarning, "retrain_outbox_scan_failed",
            {{"error", std::string(s.message())}});
      }
    }
    DispatchDue();
  }
}

}  // namespace taaco
