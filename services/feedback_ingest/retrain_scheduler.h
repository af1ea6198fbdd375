#ifndef TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_

#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/util/monotonic_clock.h"
#include "common/util/worker_pool.h"
#include "services/feedback_ingest/feedback_store.h"

namespace taaco {

struct RetrainSchedulerOptions {
  // A user's retrain is sent once no feedback arrived for this long ...
  absl::Duration quiet_period = absl::Milliseconds(300);
  // ... or at the latest this long after the first unsent change.
  absl::Duration max_delay = absl::Seconds(3);
  // Backoff after a retrain that failed (doubling, capped).
  absl::Duration initial_retry = absl::Milliseconds(500);
  absl::Duration max_retry = absl::Seconds(30);
  // Retrains in flight at once (each waits for its model to be built).
  int concurrency = 4;
  // How often the sender thread looks for due retrains; 0: no thread
  // (tests call DispatchDue themselves).
  absl::Duration poll_interval = absl::Milliseconds(50);
  // How often the whole outbox is read again, for retrains other replicas
  // queued (and any a dead replica left); 0: only at Start.
  absl::Duration outbox_scan_interval = absl::Seconds(5);
  const MonotonicClock* clock = &MonotonicClock::Real();
};

// Has personalization retrain users whose feedback changed: debounced (a
// burst of submissions becomes one request), off the request path, and
// durable end to end — pending retrains are the store's outbox, and a
// user's entry is cleared (up to the generation the request covered) only
// once personalization answers that the model was built. A retrain that
// fails, or whose answer is lost (personalization killed, restarted), is
// sent again with backoff, also across restarts of this service. Replicas
// sharing one PostgreSQL outbox each scan it, and each send is claimed in
// the store first (FeedbackStore::ClaimRetrain), so one replica sends it.
class RetrainScheduler {
 public:
  // Has `user_id`'s model rebuilt from all their feedback and returns once
  // it has been (OK) or has failed.
  using Trigger = std::function<absl::Status(const std::string& user_id)>;

  RetrainScheduler(FeedbackStore* store, Trigger trigger,
                   RetrainSchedulerOptions options = {});
  ~RetrainScheduler();

  // Loads the outbox left by a previous run and starts the sender thread.
  absl::Status Start();
  // Reads the outbox and adds the users it holds that are not pending
  // here, due at once.
  absl::Status ScanOutbox();
  // Records that `user_id` changed (the outbox already holds `generation`).
  void Notify(const std::string& user_id, int64_t generation);
  // Sends every retrain that is due and not in flight (to the pool).
  void DispatchDue();
  // Users with a retrain pending or in flight.
  size_t pending() const;
  // Waits until no retrain is in flight (its outcome recorded).
  void AwaitNoneInFlight() const;

 private:
  using TimePoint = MonotonicClock::TimePoint;
  struct Pending {
    int64_t generation = 0;
    TimePoint first_change;
    TimePoint last_change;
    TimePoint not_before;  // backoff after a failure
    absl::Duration backoff;
    bool in_flight = false;
  };
  void Send(const std::string& user_id, int64_t generation);
  void Loop();

  FeedbackStore* store_;
  Trigger trigger_;
  RetrainSchedulerOptions options_;
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, Pending> pending_ ABSL_GUARDED_BY(mutex_);
  int in_flight_ ABSL_GUARDED_BY(mutex_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread thread_;
  std::unique_ptr<WorkerPool> senders_;  // destroyed before the rest
};

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_
