#ifndef TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_
#define TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_trainer.h"
#include "services/personalization/model_registry.h"
#include "services/personalization/model_store.h"
#include "services/personalization/training_sources.h"

namespace taaco {

// What one training of a user did.
struct TrainingOutcome {
  int feedback_count = 0;
  // The stored version; none when the user had no feedback left, so that
  // their models were removed instead.
  std::optional<int64_t> model_version;
  TrainingReport report;
  double duration_ms = 0;
};

// One user's training, start to end: read their feedback and vocabulary,
// fetch the scores the tasks need, train, store the model as a new version
// and install it for Predict.
class UserModelTraining {
 public:
  // `install_mutex` is held while a model is stored and installed (and by
  // whoever deletes models), so that a deletion and a training's end never
  // interleave. Every pointer must outlive this object.
  UserModelTraining(ModelConfig config, FeedbackSource* feedback,
                    ScoreSource* scores, ModelStore* store,
                    ModelRegistry* registry, absl::Mutex* install_mutex);

  // Trains on the calling thread; stores and installs only while
  // `still_wanted` (the user's model not deleted since the start).
  absl::StatusOr<TrainingOutcome> Train(
      const std::string& user_id, const std::function<bool()>& still_wanted);

 private:
  absl::StatusOr<TrainingOutcome> RemoveModels(const std::string& user_id);

  const ModelConfig config_;
  FeedbackSource* feedback_;
  ScoreSource* scores_;
  ModelStore* store_;
  ModelRegistry* registry_;
  absl::Mutex* install_mutex_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_
