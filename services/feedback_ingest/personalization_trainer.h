#ifndef TAACO_SERVICES_FEEDBACK_INGEST_PERSONALIZATION_TRAINER_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_PERSONALIZATION_TRAINER_H_

#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "taaco/v1/personalization.grpc.pb.h"

namespace taaco {

// The retrain scheduler's trigger: asks personalization to train a user
// and waits until the model is built (Train with wait), so that the outbox
// is cleared only for models that exist. Calls in flight can be abandoned
// at once (at shutdown); they then fail and stay in the outbox.
class PersonalizationTrainer {
 public:
  PersonalizationTrainer(v1::Personalization::StubInterface* personalization,
                         absl::Duration deadline);

  // OK once personalization built the user's model from all their feedback.
  absl::Status Train(const std::string& user_id);

  // Cancels the calls in flight; later calls fail at once.
  void CancelAll();

 private:
  v1::Personalization::StubInterface* personalization_;
  absl::Duration deadline_;
  absl::Mutex mutex_;
  absl::flat_hash_set<grpc::ClientContext*> in_flight_ ABSL_GUARDED_BY(mutex_);
  bool cancelled_ ABSL_GUARDED_BY(mutex_) = false;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_PERSONALIZATION_TRAINER_H_
