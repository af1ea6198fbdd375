#ifndef TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_
#define TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/promotion_check.h"
#include "common/util/lru_map.h"
#include "services/personalization/model_registry.h"
#include "services/personalization/model_store.h"
#include "services/personalization/population_prior.h"
#include "services/personalization/training_outcome.h"
#include "services/personalization/training_sources.h"

namespace taaco {

// One user's training, start to end: read their feedback and vocabulary,
// fetch the scores the tasks need, train, store the model as a new version
// and, if PromotionCheck passes it against the serving version (else the
// prior the user is answered from), install it for Predict; a rejected
// training is tried again from another start (promotion_attempts). A
// version rejected still is stored, not served, and its weights are not
// continued from.
//
// After new feedback a training continues from the user's current model
// (its weights and optimizer state, kept in memory for the most recently
// trained users) for a few epochs over all of their feedback. It starts
// over instead — from the population prior's weights if there is one and
// `init_from_prior`, else from fresh ones — when no such state is at hand,
// when feedback was deleted or the vocabulary changed (nothing of removed
// feedback may linger in the weights), after every `full_retrain_every`
// warm ones, and when asked to settle (TrainingQueue's settle_after).
class UserModelTraining {
 public:
  struct Options {
    ModelConfig config = ModelConfig::Default();
    bool init_from_prior = true;
    // Epochs of a warm retrain.
    int warm_retrain_epochs = 15;
    // Warm retrains in a row before a full one; 0: never warm.
    int full_retrain_every = 20;
    // Users whose training state (float weights, gradients and Adam's
    // moments) is kept for their next warm retrain.
    size_t warm_states = 64;
    // How far a new version's replay accuracy may fall below the serving
    // one's and still serve (PromotionCheck).
    double promotion_tolerance = PromotionCheck::kDefaultTolerance;
    // Trainings of one new version, each from another start, until one
    // passes the check: the first continues as usual, the rest start
    // over with other seeds.
    int promotion_attempts = 2;
  };

  // `install_mutex` is held while a model is stored and installed (and by
  // whoever deletes models), so that a deletion and a training's end never
  // interleave. `prior` may be null (no population prior). Every pointer
  // must outlive this object.
  UserModelTraining(Options options, FeedbackSource* feedback,
                    ScoreSource* scores, ModelStore* store,
                    ModelRegistry* registry, const PopulationPrior* prior,
                    absl::Mutex* install_mutex);

  // Trains on the calling thread; stores and installs only while
  // `still_wanted` (the user's model not deleted since the start).
  // `settle`: in full even if a warm retrain could continue (a model
  // trained in full from the same feedback stands).
  absl::StatusOr<TrainingOutcome> Train(
      const std::string& user_id, const std::function<bool()>& still_wanted,
      bool settle = false);

  // Forgets the user's training state (their models are being deleted).
  void Forget(const std::string& user_id);

 private:
  // What a warm retrain continues from.
  struct WarmState {
    std::unique_ptr<TextEmbedder> embedder;  // the trainer's; outlives it
    std::unique_ptr<ModelTrainer> trainer;
    int64_t version = 0;  // the model version it produced
    std::vector<std::string> feedback_ids;
    Vocabulary vocabulary;
    int warm_runs = 0;  // warm retrains since the last full one
  };
  absl::StatusOr<TrainingOutcome> RemoveModels(const std::string& user_id);
  // The user's warm state if a warm retrain may continue from it (taken
  // out: it is put back after the training).
  std::shared_ptr<WarmState> TakeWarmState(const std::string& user_id,
                                           const UserFeedback& feedback);
  // A trainer that starts over: from the prior if allowed and compatible.
  absl::StatusOr<std::unique_ptr<ModelTrainer>> FreshTrainer(
      const ModelConfig& config, const Vocabulary& vocabulary,
      const TextEmbedder& embedder, bool& from_prior);

  const Options options_;
  FeedbackSource* feedback_;
  ScoreSource* scores_;
  ModelStore* store_;
  ModelRegistry* registry_;
  const PopulationPrior* prior_;
  absl::Mutex* install_mutex_;
  absl::Mutex warm_mutex_;
  LruMap<std::string, std::shared_ptr<WarmState>> warm_
      ABSL_GUARDED_BY(warm_mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_USER_MODEL_TRAINING_H_
