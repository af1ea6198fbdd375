#include "services/personalization/user_model_training.h"

#include <algorithm>
#include <utility>
#include <vector>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/promotion_check.h"
#include "common/core/model/served_model.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"
#include "services/personalization/training_fingerprint.h"

namespace taaco {

UserModelTraining::UserModelTraining(Options options, FeedbackSource* feedback,
                                     ScoreSource* scores, ModelStore* store,
                                     ModelRegistry* registry,
                                     const PopulationPrior* prior,
                                     absl::Mutex* install_mutex)
    : options_(std::move(options)),
      feedback_(feedback),
      scores_(scores),
      store_(store),
      registry_(registry),
      prior_(prior),
      install_mutex_(install_mutex),
      warm_(std::max<size_t>(1, options_.warm_states)) {}

void UserModelTraining::Forget(const std::string& user_id) {
  absl::MutexLock lock(&warm_mutex_);
  warm_.Erase(user_id);
}

absl::StatusOr<TrainingOutcome> UserModelTraining::RemoveModels(
    const std::string& user_id) {
  // No feedback (withdrawn or deleted): no model may remain.
  absl::MutexLock lock(install_mutex_);
  Forget(user_id);
  RETURN_IF_ERROR(store_->DeleteAll(user_id).status());
  registry_->Remove(user_id);
  Log(LogLevel::kInfo, "model_removed", {{"user", LoggedUserId(user_id)}});
  return TrainingOutcome{};
}

std::shared_ptr<UserModelTraining::WarmState> UserModelTraining::TakeWarmState(
    const std::string& user_id, const UserFeedback& feedback) {
  std::shared_ptr<WarmState> state;
  {
    absl::MutexLock lock(&warm_mutex_);
    if (std::shared_ptr<WarmState>* found = warm_.Find(user_id)) {
      state = std::move(*found);
    }
    warm_.Erase(user_id);
  }
  if (state == nullptr) return nullptr;
  // Only additions: every feedback it trained on is still there, in order.
  const bool only_added =
      state->feedback_ids.size() <= feedback.feedback_ids.size() &&
      std::equal(state->feedback_ids.begin(), state->feedback_ids.end(),
                 feedback.feedback_ids.begin());
  if (!only_added || state->vocabulary != feedback.vocabulary) return nullptr;
  // A correction (the person saying the robot got it wrong) is trained in
  // full: a warm retrain's few epochs do not always unlearn what the model
  // was sure of, and the next answer in that moment must be the wanted one.
  for (size_t i = state->feedback_ids.size();
       i < feedback.corrects_decision.size(); ++i) {
    if (feedback.corrects_decision[i]) return nullptr;
  }
  // And the model it produced is still the one serving (not deleted, not
  // replaced by a training elsewhere).
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      registry_->Get(user_id);
  if (!serving.ok() || (*serving)->meta.version != state->version) {
    return nullptr;
  }
  return state;
}

absl::StatusOr<std::unique_ptr<ModelTrainer>> UserModelTraining::FreshTrainer(
    const ModelConfig& config, const Vocabulary& vocabulary,
    const TextEmbedder& embedder, bool& from_prior) {
  from_prior = false;
  if (options_.init_from_prior && prior_ != nullptr) {
    if (std::shared_ptr<const ModelSnapshot> prior = prior_->snapshot()) {
      absl::StatusOr<std::unique_ptr<ModelTrainer>> trainer =
          ModelTrainer::FromPrior(*prior, config, vocabulary, embedder);
      if (trainer.ok()) {
        from_prior = true;
        return trainer;
      }
      // A prior of another shape or embedder (the configuration changed
      // since it was trained): start from fresh weights.
      Log(LogLevel::kWarning, "prior_not_usable",
          {{"error", std::string(trainer.status().message())}});
    }
  }
  return ModelTrainer::Create(config, vocabulary, embedder);
}

absl::StatusOr<TrainingOutcome> UserModelTraining::Train(
    const std::string& user_id, const std::function<bool()>& still_wanted,
    bool settle) {
  const absl::Time start = absl::Now();
  // One training of a user at a time across replicas; the queue retries.
  ASSIGN_OR_RETURN(const bool leased, store_->TryTrainingLease(user_id));
  if (!leased) {
    return absl::UnavailableError(
        absl::StrCat("user ", user_id, " is being trained by another replica"));
  }
  absl::Cleanup release = [&] { store_->ReleaseTrainingLease(user_id); };
  ASSIGN_OR_RETURN(UserFeedback feedback, feedback_->Read(user_id));
  if (feedback.tasks.empty()) return RemoveModels(user_id);
  ASSIGN_OR_RETURN(const std::vector<Datapoint> datapoints,
                   ExpandForTraining(feedback.tasks, feedback.vocabulary));

  TrainingOutcome outcome;
  if (settle) Forget(user_id);
  std::shared_ptr<WarmState> state = TakeWarmState(user_id, feedback);
  if (state != nullptr && state->feedback_ids == feedback.feedback_ids) {
    // Trained from exactly this feedback already (a repeated request): the
    // serving model stands.
    ASSIGN_OR_RETURN(const std::shared_ptr<const ServingModel> serving,
                     registry_->Get(user_id));
    absl::MutexLock warm(&warm_mutex_);
    warm_.Put(user_id, std::move(state));
    return UnchangedOutcome(serving->meta);
  }
  TrainingFingerprint fingerprint;
  fingerprint.Add(options_.config.ToString());
  fingerprint.AddVocabulary(feedback.vocabulary);
  for (const std::string& id : feedback.feedback_ids) fingerprint.Add(id);
  // A warm retrain's model is marked as such: a repeated request finds
  // either kind and trains nothing, a settle only one trained in full.
  TrainingFingerprint warm_fingerprint = fingerprint;
  warm_fingerprint.Add("warm");
  // Trained from exactly this already, maybe by another replica (a retrain
  // request repeated after the replica that sent it died): the stored
  // model stands, unless its blob cannot be loaded (then this training
  // writes a good one).
  ASSIGN_OR_RETURN(const std::optional<ModelMeta> stored,
                   store_->LatestMeta(user_id));
  // (A version kept only because a rollback pinned another is judged once
  // the pin ends.)
  bool same_as_stored =
      stored.has_value() &&
      (stored->trained_from == fingerprint.Hex() ||
       (!settle && stored->trained_from == warm_fingerprint.Hex()));
  if (same_as_stored && stored->rejection_reason == ModelStore::kPinnedReason) {
    ASSIGN_OR_RETURN(const ServingVersion now, store_->ServingOf(user_id));
    same_as_stored = now.pinned;
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      same_as_stored ? registry_->Get(user_id)
                     : absl::NotFoundError("trained from other feedback");
  if (serving.ok() && !(*serving)->meta.older_than_stored) {
    if (state != nullptr) {
      absl::MutexLock warm(&warm_mutex_);
      warm_.Put(user_id, std::move(state));
    }
    return UnchangedOutcome(*stored);
  }
  if (state != nullptr && (options_.warm_retrain_epochs <= 0 ||
                           state->warm_runs >= options_.full_retrain_every)) {
    state = nullptr;  // time for a full retrain
  }
  TrainingSchedule schedule;
  if (state != nullptr) {
    outcome.warm_started = true;
    ++state->warm_runs;
    schedule = {.from_current_weights = true,
                .epochs = options_.warm_retrain_epochs};
  } else {
    state = std::make_shared<WarmState>();
    ASSIGN_OR_RETURN(state->embedder, scores_->Embedder());
    ASSIGN_OR_RETURN(state->trainer,
                     FreshTrainer(options_.config, feedback.vocabulary,
                                  *state->embedder, outcome.from_prior));
    // From the prior: its weights are the start, trained the full schedule.
    schedule.from_current_weights = outcome.from_prior;
  }
  // What the new version must not be worse than: the serving version, else
  // the prior the user is answered from.
  std::shared_ptr<const ServingModel> baseline;
  std::string baseline_name;
  if (absl::StatusOr<std::shared_ptr<const ServingModel>> current =
          registry_->Get(user_id);
      current.ok()) {
    baseline = *std::move(current);
    baseline_name = absl::StrCat("version ", baseline->meta.version);
  } else if (!absl::IsNotFound(current.status()) &&
             !absl::IsDataLoss(current.status())) {
    return current.status();  // cannot check now: retried
  } else if (prior_ != nullptr) {
    baseline = prior_->serving();
    if (baseline != nullptr) {
      baseline_name = absl::StrCat("prior version ", baseline->meta.version);
    }
  }
  ASSIGN_OR_RETURN(
      const std::vector<Datapoint> replay,
      PromotionCheck::ReplayPoints(feedback.tasks, feedback.vocabulary));
  std::vector<ConceptPair> required =
      state->trainer->featurizer().RequiredScores(feedback.tasks);
  if (baseline != nullptr) {
    for (ConceptPair& pair :
         PromotionCheck::RequiredScores(*baseline->model, replay)) {
      required.push_back(std::move(pair));
    }
  }
  ASSIGN_OR_RETURN(const ConceptScoreTable scores, scores_->Scores(required));

  // While a rollback pins the serving version nothing trained here serves:
  // one attempt is enough to show what the feedback would make.
  ASSIGN_OR_RETURN(const ServingVersion serving_now,
                   store_->ServingOf(user_id));
  const int attempts = serving_now.pinned ? 1 : options_.promotion_attempts;
  ModelConfig config = options_.config;
  TrainingReport report;
  std::unique_ptr<const ServedModel> served;
  PromotionCheck::Verdict verdict;
  for (int attempt = 0;; ++attempt) {
    if (attempt > 0) {
      // A rejected training is tried once more from another start (fresh
      // weights of another seed, or the prior's): a training that happened
      // to settle badly should not hold back what the person taught.
      config.seed = options_.config.seed + 7919 * attempt;
      ASSIGN_OR_RETURN(state->trainer,
                       FreshTrainer(config, feedback.vocabulary,
                                    *state->embedder, outcome.from_prior));
      schedule = {.from_current_weights = outcome.from_prior};
      outcome.warm_started = false;
    }
    ASSIGN_OR_RETURN(report,
                     state->trainer->Train(datapoints, scores,
                                           DefaultStateConflicts(), schedule));
    ASSIGN_OR_RETURN(
        served, ServedModel::FromSnapshot(state->trainer->snapshot(), nullptr));
    const absl::Time replay_start = absl::Now();
    ASSIGN_OR_RETURN(verdict,
                     PromotionCheck::Decide(
                         *served, baseline ? baseline->model.get() : nullptr,
                         replay, scores, options_.promotion_tolerance));
    outcome.replay_ms += absl::ToDoubleMilliseconds(absl::Now() - replay_start);
    if (verdict.promote || attempt + 1 >= attempts) break;
  }
  ModelRecord record;
  record.blob = state->trainer->Serialize();
  record.meta =
      TrainedModelMeta(report, static_cast<int>(feedback.tasks.size()), config);
  record.meta.trained_from =
      (outcome.warm_started ? warm_fingerprint : fingerprint).Hex();
  record.meta.promoted = verdict.promote;
  record.meta.rejection_reason = verdict.reason;
  record.meta.replay = verdict.candidate;
  record.meta.new_prohibited = verdict.new_prohibited;
  record.meta.baseline = baseline_name;
  record.meta.baseline_replay = verdict.baseline;
  {
    absl::MutexLock lock(install_mutex_);
    if (!still_wanted()) {
      Log(LogLevel::kInfo, "training_discarded",
          {{"user", LoggedUserId(user_id)}});
      return absl::AbortedError(absl::StrCat(
          "the model of user ", user_id, " was deleted during its training"));
    }
    ASSIGN_OR_RETURN(record.meta, store_->Put(user_id, record));
    if (record.meta.promoted) {
      registry_->Install(user_id, std::make_shared<ServingModel>(
                                      std::move(served), record.meta));
      if (!outcome.warm_started) state->warm_runs = 0;
      state->version = record.meta.version;
      state->feedback_ids = std::move(feedback.feedback_ids);
      state->vocabulary = std::move(feedback.vocabulary);
      absl::MutexLock warm(&warm_mutex_);
      warm_.Put(user_id, std::move(state));
    }
    // A rejected candidate's weights are not continued from: the next
    // training starts over.
  }
  outcome.meta = record.meta;
  outcome.feedback_count = record.meta.feedback_count;
  outcome.model_version = record.meta.version;
  outcome.report = report;
  outcome.duration_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  Log(LogLevel::kInfo, "model_trained",
      {{"user", LoggedUserId(user_id)},
       {"version", std::to_string(record.meta.version)},
       {"feedback", std::to_string(outcome.feedback_count)},
       {"datapoints", std::to_string(report.datapoints)},
       {"train_accuracy", std::to_string(report.train_accuracy)},
       {"start", outcome.warm_started ? "warm"
                 : outcome.from_prior ? "prior"
                                      : "fresh"},
       {"promoted", record.meta.promoted ? "true" : "false"},
       {"replay_accuracy", std::to_string(record.meta.replay.accuracy())},
       {"baseline_accuracy",
        std::to_string(record.meta.baseline_replay.accuracy())},
       {"new_prohibited", std::to_string(record.meta.new_prohibited)},
       {"replay_ms", std::to_string(outcome.replay_ms)},
       {"ms", std::to_string(static_cast<int64_t>(outcome.duration_ms))}});
  return outcome;
}

}  // namespace taaco
