#include "services/personalization/population_prior.h"

#include <utility>
#include <vector>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/request_validation.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/vocabulary_union.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/served_model.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"
#include "services/personalization/training_fingerprint.h"

namespace taaco {

// The consenting users' feedback as one training pools it.
struct PopulationPrior::Pool {
  Vocabulary vocabulary;
  std::vector<TaskFeedback> tasks;
  int contributors = 0;
  TrainingFingerprint fingerprint;
};

PopulationPrior::PopulationPrior(Options options, FeedbackSource* feedback,
                                 ScoreSource* scores, ModelStore* store,
                                 absl::Mutex* install_mutex)
    : options_(std::move(options)),
      feedback_(feedback),
      scores_(scores),
      store_(store),
      install_mutex_(install_mutex) {}

absl::Status PopulationPrior::LoadStored() { return RefreshFromStore(); }

absl::Status PopulationPrior::RefreshFromStore() const {
  ASSIGN_OR_RETURN(std::optional<ModelRecord> record,
                   store_->Serving(ModelStore::kPriorOwner));
  if (!record.has_value()) {
    absl::MutexLock lock(&mutex_);
    serving_ = nullptr;
    snapshot_ = nullptr;
    checked_at_ = absl::Now();
    return absl::OkStatus();
  }
  {
    absl::MutexLock lock(&mutex_);
    checked_at_ = absl::Now();
    if (serving_ != nullptr && serving_->meta.version == record->meta.version) {
      return absl::OkStatus();
    }
  }
  ASSIGN_OR_RETURN(ModelSnapshot snapshot, DecodeModelSnapshot(record->blob));
  ASSIGN_OR_RETURN(std::unique_ptr<const ServedModel> served,
                   ServedModel::FromSnapshot(snapshot, nullptr));
  absl::MutexLock lock(&mutex_);
  serving_ = std::make_shared<ServingModel>(std::move(served), record->meta);
  snapshot_ = std::make_shared<const ModelSnapshot>(std::move(snapshot));
  return absl::OkStatus();
}

void PopulationPrior::RefreshIfShared() const {
  if (!store_->shared()) return;
  {
    absl::MutexLock lock(&mutex_);
    if (absl::Now() - checked_at_ < absl::Seconds(1)) return;
    checked_at_ = absl::Now();  // one caller checks, the others go on
  }
  // Another replica may have trained or removed the prior.
  absl::StatusOr<ServingVersion> newest =
      store_->ServingOf(ModelStore::kPriorOwner);
  if (!newest.ok()) return;  // the store is down: keep serving
  std::shared_ptr<const ServingModel> current;
  {
    absl::MutexLock lock(&mutex_);
    current = serving_;
  }
  const int64_t have = current == nullptr ? 0 : current->meta.version;
  if (newest->version != have) {
    if (absl::Status s = RefreshFromStore(); !s.ok()) {
      Log(LogLevel::kWarning, "prior_refresh_failed",
          {{"error", std::string(s.message())}});
    }
  }
}

std::shared_ptr<const ServingModel> PopulationPrior::serving() const {
  RefreshIfShared();
  absl::MutexLock lock(&mutex_);
  return serving_;
}

std::shared_ptr<const ModelSnapshot> PopulationPrior::snapshot() const {
  RefreshIfShared();
  absl::MutexLock lock(&mutex_);
  return snapshot_;
}

absl::StatusOr<PopulationPrior::Pool> PopulationPrior::ReadPool() {
  ASSIGN_OR_RETURN(const std::vector<std::string> user_ids,
                   feedback_->PriorContributors());
  Pool pool;
  pool.fingerprint.Add(options_.config.ToString());
  for (const std::string& user_id : user_ids) {
    ASSIGN_OR_RETURN(UserFeedback user, feedback_->Read(user_id));
    if (user.tasks.empty()) continue;
    if (pool.tasks.size() + user.tasks.size() >
        static_cast<size_t>(options_.max_feedback)) {
      Log(LogLevel::kWarning, "prior_contributor_left_out",
          {{"user", LoggedUserId(user_id)}, {"reason", "max_feedback"}});
      continue;
    }
    Vocabulary merged = UnionVocabulary({&pool.vocabulary, &user.vocabulary});
    if (!ValidateVocabulary(merged, "vocabulary").ok()) {
      Log(LogLevel::kWarning, "prior_contributor_left_out",
          {{"user", LoggedUserId(user_id)}, {"reason", "vocabulary limits"}});
      continue;
    }
    pool.vocabulary = std::move(merged);
    pool.fingerprint.Add(user_id);
    pool.fingerprint.AddVocabulary(user.vocabulary);
    for (const std::string& id : user.feedback_ids) pool.fingerprint.Add(id);
    pool.tasks.insert(pool.tasks.end(),
                      std::make_move_iterator(user.tasks.begin()),
                      std::make_move_iterator(user.tasks.end()));
    ++pool.contributors;
  }
  return pool;
}

absl::StatusOr<TrainingOutcome> PopulationPrior::Remove() {
  absl::MutexLock install(install_mutex_);
  RETURN_IF_ERROR(store_->DeleteAll(ModelStore::kPriorOwner).status());
  absl::MutexLock lock(&mutex_);
  if (serving_ != nullptr) Log(LogLevel::kInfo, "prior_removed", {});
  serving_ = nullptr;
  snapshot_ = nullptr;
  return TrainingOutcome{};
}

absl::StatusOr<TrainingOutcome> PopulationPrior::Train() {
  absl::MutexLock train(&train_mutex_);
  const absl::Time start = absl::Now();
  ASSIGN_OR_RETURN(const bool leased,
                   store_->TryTrainingLease(ModelStore::kPriorOwner));
  if (!leased) {
    return absl::UnavailableError(
        "the population prior is being trained by another replica");
  }
  absl::Cleanup release = [&] {
    store_->ReleaseTrainingLease(ModelStore::kPriorOwner);
  };
  // Another replica may have trained one since this one last looked.
  RETURN_IF_ERROR(RefreshFromStore());
  ASSIGN_OR_RETURN(Pool pool, ReadPool());
  if (pool.contributors == 0) {
    trained_fingerprint_ = pool.fingerprint.value();
    trained_contributors_ = 0;
    return Remove();
  }
  if (std::shared_ptr<const ServingModel> current = serving();
      current != nullptr && trained_fingerprint_ == pool.fingerprint.value()) {
    TrainingOutcome unchanged = UnchangedOutcome(current->meta);
    unchanged.contributors = trained_contributors_;
    return unchanged;
  }
  // The pooled vocabulary contains every member's, so every condition and
  // explanation of every task is in it.
  ASSIGN_OR_RETURN(const std::vector<Datapoint> datapoints,
                   ExpandForTraining(pool.tasks, pool.vocabulary));
  ASSIGN_OR_RETURN(const std::unique_ptr<TextEmbedder> embedder,
                   scores_->Embedder());
  ASSIGN_OR_RETURN(
      std::unique_ptr<ModelTrainer> trainer,
      ModelTrainer::Create(options_.config, pool.vocabulary, *embedder));
  ASSIGN_OR_RETURN(
      const ConceptScoreTable scores,
      scores_->Scores(trainer->featurizer().RequiredScores(pool.tasks)));
  ASSIGN_OR_RETURN(const TrainingReport report,
                   trainer->Train(datapoints, scores));

  ModelRecord record;
  record.blob = trainer->Serialize();
  auto snapshot = std::make_shared<const ModelSnapshot>(trainer->snapshot());
  trainer.reset();
  ASSIGN_OR_RETURN(std::unique_ptr<const ServedModel> served,
                   ServedModel::FromSnapshot(*snapshot, nullptr));
  record.meta = TrainedModelMeta(report, static_cast<int>(pool.tasks.size()),
                                 options_.config);
  record.meta.trained_from = pool.fingerprint.Hex();
  {
    absl::MutexLock install(install_mutex_);
    // Only the newest prior is kept: an older one may hold feedback of
    // users who have since revoked their consent or been deleted.
    ASSIGN_OR_RETURN(record.meta.version,
                     store_->Replace(ModelStore::kPriorOwner, record));
    absl::MutexLock lock(&mutex_);
    serving_ = std::make_shared<ServingModel>(std::move(served), record.meta);
    snapshot_ = std::move(snapshot);
  }
  trained_fingerprint_ = pool.fingerprint.value();
  trained_contributors_ = pool.contributors;
  TrainingOutcome outcome;
  outcome.feedback_count = record.meta.feedback_count;
  outcome.model_version = record.meta.version;
  outcome.report = report;
  outcome.contributors = pool.contributors;
  outcome.duration_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  Log(LogLevel::kInfo, "prior_trained",
      {{"version", std::to_string(record.meta.version)},
       {"contributors", std::to_string(pool.contributors)},
       {"feedback", std::to_string(outcome.feedback_count)},
       {"datapoints", std::to_string(report.datapoints)},
       {"ms", std::to_string(static_cast<int64_t>(outcome.duration_ms))}});
  return outcome;
}

}  // namespace taaco
