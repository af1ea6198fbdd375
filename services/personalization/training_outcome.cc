#include "services/personalization/training_outcome.h"

#include "absl/time/clock.h"

namespace taaco {

ModelMeta TrainedModelMeta(const TrainingReport& report, int feedback_count,
                           const ModelConfig& config) {
  ModelMeta meta;
  meta.feedback_count = feedback_count;
  meta.datapoints = report.datapoints;
  meta.train_loss = report.final_loss;
  meta.train_accuracy = report.train_accuracy;
  meta.trained_unix_ms = absl::ToUnixMillis(absl::Now());
  meta.config = config.ToString();
  return meta;
}

TrainingOutcome UnchangedOutcome(const ModelMeta& serving) {
  TrainingOutcome outcome;
  outcome.feedback_count = serving.feedback_count;
  outcome.model_version = serving.version;
  outcome.report.final_loss = serving.train_loss;
  outcome.report.train_accuracy = serving.train_accuracy;
  outcome.report.datapoints = serving.datapoints;
  outcome.unchanged = true;
  outcome.meta = serving;
  return outcome;
}

}  // namespace taaco
