#ifndef TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_
#define TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_

#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "common/util/worker_pool.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {

// Runs users' trainings off the request path: at most `threads` at once;
// requests for a user whose training is queued join it, requests during a
// run cause exactly one more run afterwards (it must see the newer
// feedback). A run that fails with UNAVAILABLE (a dependency is down) is
// retried with backoff until it succeeds, so retraining catches up.
class TrainingQueue {
 public:
  using TrainFn =
      std::function<absl::StatusOr<v1::TrainResponse>(const std::string&)>;

  TrainingQueue(TrainFn train, int threads,
                absl::Duration initial_retry = absl::Milliseconds(500),
                absl::Duration max_retry = absl::Seconds(30));
  ~TrainingQueue();

  // Schedules a training of `user_id`. The returned waiter completes with
  // the result of the first run that starts after this call.
  class Waiter {
   public:
    absl::StatusOr<v1::TrainResponse> Wait() {
      done_.WaitForNotification();
      return result_;
    }

   private:
    friend class TrainingQueue;
    absl::Notification done_;
    absl::StatusOr<v1::TrainResponse> result_ = absl::UnknownError("pending");
  };
  std::shared_ptr<Waiter> Schedule(const std::string& user_id);

  bool InProgress(const std::string& user_id) const;

 private:
  struct UserState {
    bool queued = false;
    bool running = false;
    bool rerun = false;
    absl::Time retry_at = absl::InfiniteFuture();
    absl::Duration backoff;
    std::vector<std::shared_ptr<Waiter>> waiting;  // for the next run
  };
  void Run(const std::string& user_id);
  void RetryLoop();
  void EnqueueLocked(const std::string& user_id, UserState& state)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  TrainFn train_;
  absl::Duration initial_retry_;
  absl::Duration max_retry_;
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, UserState> users_ ABSL_GUARDED_BY(mutex_);
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread retry_thread_;
  WorkerPool pool_;  // last: drains before the rest is destroyed
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_TRAINING_QUEUE_H_
