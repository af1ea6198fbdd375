#ifndef TAACO_SERVICES_PERSONALIZATION_TRAINING_OUTCOME_H_
#define TAACO_SERVICES_PERSONALIZATION_TRAINING_OUTCOME_H_

#include <cstdint>
#include <optional>
#include <string>

#include "common/core/model/model_config.h"
#include "common/core/model/model_trainer.h"
#include "services/personalization/model_store.h"

namespace taaco {

// What one training of a user's model (or of the population prior) did.
struct TrainingOutcome {
  int feedback_count = 0;
  // The stored version; none when there was no feedback left to train
  // from, so that the models were removed instead.
  std::optional<int64_t> model_version;
  TrainingReport report;
  double duration_ms = 0;
  // Nothing changed since the last training: the serving model stands.
  bool unchanged = false;
  // Continued from the user's current model instead of starting over.
  bool warm_started = false;
  // Started from the population prior's weights.
  bool from_prior = false;
  // The population prior: how many users' feedback it pooled.
  int contributors = 0;
  // The version's meta as stored: whether it serves (PromotionCheck), why
  // not, and the check's figures.
  ModelMeta meta;
  // Wall time of the promotion check's replay of both models.
  double replay_ms = 0;
};

// What a store keeps about a model a training just made (its version is
// set when stored).
ModelMeta TrainedModelMeta(const TrainingReport& report, int feedback_count,
                           const ModelConfig& config);

// The outcome of a training that found nothing new: that of the version
// trained from the same (serving, or a rejected candidate).
TrainingOutcome UnchangedOutcome(const ModelMeta& serving);

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_TRAINING_OUTCOME_H_
