#include "services/personalization/user_model_training.h"

#include <utility>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/served_model.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"

namespace taaco {

UserModelTraining::UserModelTraining(ModelConfig config,
                                     FeedbackSource* feedback,
                                     ScoreSource* scores, ModelStore* store,
                                     ModelRegistry* registry,
                                     absl::Mutex* install_mutex)
    : config_(std::move(config)),
      feedback_(feedback),
      scores_(scores),
      store_(store),
      registry_(registry),
      install_mutex_(install_mutex) {}

absl::StatusOr<TrainingOutcome> UserModelTraining::RemoveModels(
    const std::string& user_id) {
  // No feedback (withdrawn or deleted): no model may remain.
  absl::MutexLock lock(install_mutex_);
  RETURN_IF_ERROR(store_->DeleteAll(user_id).status());
  registry_->Remove(user_id);
  Log(LogLevel::kInfo, "model_removed", {{"user_id", user_id}});
  return TrainingOutcome{};
}

absl::StatusOr<TrainingOutcome> UserModelTraining::Train(
    const std::string& user_id, const std::function<bool()>& still_wanted) {
  const absl::Time start = absl::Now();
  ASSIGN_OR_RETURN(const UserFeedback feedback, feedback_->Read(user_id));
  if (feedback.tasks.empty()) return RemoveModels(user_id);
  ASSIGN_OR_RETURN(const std::vector<Datapoint> datapoints,
                   ExpandForTraining(feedback.tasks, feedback.vocabulary));

  ASSIGN_OR_RETURN(const std::unique_ptr<TextEmbedder> embedder,
                   scores_->Embedder());
  ASSIGN_OR_RETURN(
      std::unique_ptr<ModelTrainer> trainer,
      ModelTrainer::Create(config_, feedback.vocabulary, *embedder));
  std::vector<ConceptPair> pairs;
  absl::flat_hash_set<std::string> seen;
  for (const TaskFeedback& task : feedback.tasks) {
    for (ConceptPair& pair : trainer->featurizer().RequiredScores(task.task)) {
      if (seen.insert(ConceptScoreTable::Key(pair.type, pair.item,
                                             pair.concept_text))
              .second) {
        pairs.push_back(std::move(pair));
      }
    }
  }
  ASSIGN_OR_RETURN(const ConceptScoreTable scores, scores_->Scores(pairs));
  ASSIGN_OR_RETURN(const TrainingReport report,
                   trainer->Train(datapoints, scores));

  ModelRecord record;
  record.blob = trainer->Serialize();
  ASSIGN_OR_RETURN(std::unique_ptr<const ServedModel> served,
                   ServedModel::FromSnapshot(trainer->snapshot(), nullptr));
  trainer.reset();  // the float weights and gradients are not needed now
  record.meta.feedback_count = static_cast<int>(feedback.tasks.size());
  record.meta.datapoints = report.datapoints;
  record.meta.train_loss = report.final_loss;
  record.meta.train_accuracy = report.train_accuracy;
  record.meta.trained_unix_ms = absl::ToUnixMillis(absl::Now());
  record.meta.config = config_.ToString();
  TrainingOutcome outcome;
  {
    absl::MutexLock lock(install_mutex_);
    if (!still_wanted()) {
      Log(LogLevel::kInfo, "training_discarded", {{"user_id", user_id}});
      return absl::AbortedError(absl::StrCat(
          "the model of user ", user_id, " was deleted during its training"));
    }
    ASSIGN_OR_RETURN(record.meta.version, store_->Put(user_id, record));
    registry_->Install(user_id, std::make_shared<ServingModel>(
                                    std::move(served), record.meta));
  }
  outcome.feedback_count = record.meta.feedback_count;
  outcome.model_version = record.meta.version;
  outcome.report = report;
  outcome.duration_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  Log(LogLevel::kInfo, "model_trained",
      {{"user_id", user_id},
       {"version", std::to_string(record.meta.version)},
       {"feedback", std::to_string(outcome.feedback_count)},
       {"datapoints", std::to_string(report.datapoints)},
       {"train_accuracy", std::to_string(report.train_accuracy)},
       {"ms", std::to_string(static_cast<int64_t>(outcome.duration_ms))}});
  return outcome;
}

}  // namespace taaco
