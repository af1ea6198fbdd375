#ifndef TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_

#include <functional>
#include <string>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "services/feedback_ingest/feedback_store.h"

namespace taaco {

struct RetrainSchedulerOptions {
  // A user's retrain is sent once no feedback arrived for this long ...
  absl::Duration quiet_period = absl::Milliseconds(300);
  // ... or at the latest this long after the first unsent change.
  absl::Duration max_delay = absl::Seconds(3);
  // Backoff while personalization is unreachable (doubling, capped).
  absl::Duration initial_retry = absl::Milliseconds(500);
  absl::Duration max_retry = absl::Seconds(30);
};

// Asks personalization to retrain users whose feedback changed: debounced
// (a burst of submissions becomes one request), off the request path, and
// durable — pending requests are the store's outbox, so they survive a
// restart and are retried until personalization accepts them.
class RetrainScheduler {
 public:
  // Sends one retrain request; OK once personalization accepted it.
  using Trigger = std::function<absl::Status(const std::string& user_id)>;

  RetrainScheduler(FeedbackStore* store, Trigger trigger,
                   RetrainSchedulerOptions options = {});
  ~RetrainScheduler();

  // Loads the outbox left by a previous run and starts the sender thread.
  absl::Status Start();
  // Records that `user_id` changed (the outbox already holds `generation`).
  void Notify(const std::string& user_id, int64_t generation);

 private:
  struct Pending {
    int64_t generation = 0;
    absl::Time first_change;
    absl::Time last_change;
    absl::Time not_before;  // backoff after a failure
    absl::Duration backoff;
  };
  void Loop();

  FeedbackStore* store_;
  Trigger trigger_;
  RetrainSchedulerOptions options_;
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, Pending> pending_ ABSL_GUARDED_BY(mutex_);
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread thread_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_RETRAIN_SCHEDULER_H_
