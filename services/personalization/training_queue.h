#ifndef TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_
#define TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "common/util/lru_map.h"
#include "common/util/monotonic_clock.h"
#include "common/util/worker_pool.h"
#include "services/personalization/training_outcome.h"

namespace taaco {

// Runs users' trainings off the request path: at most `threads` at once;
// requests for a user whose training is queued join it, requests during a
// run cause exactly one more run afterwards (it must see the newer
// feedback). A run that fails is retried with backoff until one succeeds
// (UNAVAILABLE, a dependency down, from `initial_retry` doubling to
// `max_retry`; other failures doubling to `max_failure_retry`), and the
// failure is remembered for GetModelInfo. Retry times are on the monotonic
// clock.
//
// A warm-started run that succeeded is settled: once the user has asked
// for nothing for `settle_after`, one more run trains in full (`settle`),
// since a few epochs from the last weights leave the model below what a
// full training on the same feedback reaches. Settling waits for a queue
// with nothing else to do, so that it delays someone's new feedback by at
// most the one training it is in.
class TrainingQueue {
 public:
  // Trains `user_id` now. `still_wanted` turns false if the user's model
  // was deleted since the run started: the run must then store nothing.
  // `settle`: train in full, not warm.
  using TrainFn = std::function<absl::StatusOr<TrainingOutcome>(
      const std::string& user_id, const std::function<bool()>& still_wanted,
      bool settle)>;

  struct Options {
    int threads = 1;
    absl::Duration initial_retry = absl::Milliseconds(500);
    absl::Duration max_retry = absl::Seconds(30);
    absl::Duration max_failure_retry = absl::Minutes(10);
    // How often a thread looks for retries that are due; 0: no thread
    // (tests call StartDueRetries themselves).
    absl::Duration retry_poll_interval = absl::Milliseconds(100);
    const MonotonicClock* clock = &MonotonicClock::Real();
    // After a warm-started run, how long without a request before the
    // user's model is trained in full; 0: never.
    absl::Duration settle_after = absl::ZeroDuration();
  };

  TrainingQueue(TrainFn train, Options options);
  ~TrainingQueue();

  // Schedules a training of `user_id`. The returned waiter completes with
  // the result of the first run that starts after this call.
  class Waiter {
   public:
    absl::StatusOr<TrainingOutcome> Wait() {
      done_.WaitForNotification();
      return result_;
    }

   private:
    friend class TrainingQueue;
    absl::Notification done_;
    absl::StatusOr<TrainingOutcome> result_ = absl::UnknownError("pending");
  };
  std::shared_ptr<Waiter> Schedule(const std::string& user_id);

  bool InProgress(const std::string& user_id) const;

  // The user's model is being deleted: a run in progress stores nothing and
  // a pending retry of a failed run is dropped; runs still to start (which
  // read the feedback as it will be then) stay.
  void NoteDeletion(const std::string& user_id);

  // Why the user's trainings have been failing, if they have.
  struct Failure {
    std::string error;
    absl::Time when;
    int attempts = 0;
  };
  std::optional<Failure> LastFailure(const std::string& user_id) const;

  // Queues every failed run whose retry is due, and, if nothing else is
  // queued or running, one settling run that is due.
  void StartDueRetries();

 private:
  struct UserState {
    bool queued = false;
    bool running = false;
    bool rerun = false;
    bool deleted = false;  // since the current run started
    std::optional<MonotonicClock::TimePoint> retry_at;
    std::optional<MonotonicClock::TimePoint> settle_at;
    bool settle = false;  // the queued run trains in full
    absl::Duration backoff;
    std::vector<std::shared_ptr<Waiter>> waiting;  // for the next run
  };
  void Run(const std::string& user_id);
  void RecordOutcome(const std::string& user_id,
                     const absl::StatusOr<TrainingOutcome>& result);
  void RetryLoop();
  void EnqueueLocked(const std::string& user_id, UserState& state)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  // Runs queued or running.
  int busy_ ABSL_GUARDED_BY(mutex_) = 0;

  TrainFn train_;
  Options options_;
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, UserState> users_ ABSL_GUARDED_BY(mutex_);
  // Failures of recent users, until their next success; bounded.
  mutable LruMap<std::string, Failure> failures_ ABSL_GUARDED_BY(mutex_){10000};
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread retry_thread_;
  WorkerPool pool_;  // last: drains before the rest is destroyed
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_
