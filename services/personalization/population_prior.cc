#include "services/personalization/population_prior.h"

#include <algorithm>
#include <utility>
#include <vector>

#include "absl/cleanup/cleanup.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/random/random.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "common/api/request_validation.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/vocabulary_union.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/promotion_check.h"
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
  // Per contributor: id, own vocabulary, and where its tasks are in `tasks`.
  struct Member {
    std::string user_id;
    Vocabulary vocabulary;
    size_t first_task = 0;
    size_t tasks = 0;
  };
  std::vector<Member> members;
};

namespace {

std::string Digest(absl::string_view salt, absl::string_view user_id) {
  TrainingFingerprint digest;
  digest.Add(salt);
  digest.Add(user_id);
  return digest.Hex();
}

// What a prior stores of its contributors: a salt, then each one's digest,
// with its left-out figures if it was left out ("salt:d1=40/31/2,d2,...").
struct ContributorRecord {
  std::string salt;
  absl::flat_hash_map<std::string, std::optional<ReplayFigures>> figures;
};

std::string EncodeContributors(
    const std::vector<std::string>& user_ids,
    const absl::flat_hash_map<std::string, ReplayFigures>& left_out) {
  absl::BitGen random;
  const std::string salt =
      absl::StrFormat("%016x", absl::Uniform<uint64_t>(random));
  std::vector<std::string> entries;
  entries.reserve(user_ids.size());
  for (const std::string& id : user_ids) {
    std::string entry = Digest(salt, id);
    if (auto it = left_out.find(id); it != left_out.end()) {
      absl::StrAppend(&entry, "=", it->second.points, "/", it->second.correct,
                      "/", it->second.prohibited);
    }
    entries.push_back(std::move(entry));
  }
  std::sort(entries.begin(), entries.end());
  return absl::StrCat(salt, ":", absl::StrJoin(entries, ","));
}

// Nothing (no salt) for a prior stored before contributors were recorded.
ContributorRecord DecodeContributors(absl::string_view stored) {
  ContributorRecord record;
  const size_t colon = stored.find(':');
  if (colon == absl::string_view::npos) return record;
  record.salt = std::string(stored.substr(0, colon));
  for (absl::string_view entry :
       absl::StrSplit(stored.substr(colon + 1), ',', absl::SkipEmpty())) {
    const std::vector<absl::string_view> parts = absl::StrSplit(entry, '=');
    std::optional<ReplayFigures> figures;
    if (parts.size() == 2) {
      const std::vector<absl::string_view> numbers =
          absl::StrSplit(parts[1], '/');
      ReplayFigures read;
      if (numbers.size() == 3 && absl::SimpleAtoi(numbers[0], &read.points) &&
          absl::SimpleAtoi(numbers[1], &read.correct) &&
          absl::SimpleAtoi(numbers[2], &read.prohibited)) {
        figures = read;
      }
    }
    record.figures[parts[0]] = figures;
  }
  return record;
}

}  // namespace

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
    pool.members.push_back(
        {user_id, user.vocabulary, pool.tasks.size(), user.tasks.size()});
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

absl::StatusOr<absl::flat_hash_map<std::string, ReplayFigures>>
PopulationPrior::LeftOutFigures(
    const Pool& pool, const ConceptScoreTable& scores,
    const TextEmbedder& embedder,
    const std::function<bool(const std::string&)>& judged_before) const {
  absl::flat_hash_map<std::string, ReplayFigures> figures;
  if (pool.members.size() < 2 || options_.check_contributors <= 0) {
    return figures;
  }
  // A fixed choice: those the serving prior was judged on first, then by a
  // hash of their ids, so that successive priors are compared on the same
  // people while they consent.
  std::vector<size_t> order(pool.members.size());
  std::vector<std::pair<bool, std::string>> rank(pool.members.size());
  for (size_t i = 0; i < order.size(); ++i) {
    order[i] = i;
    rank[i] = {!judged_before(pool.members[i].user_id),
               Digest("left-out", pool.members[i].user_id)};
  }
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return rank[a] < rank[b]; });
  order.resize(std::min<size_t>(order.size(), options_.check_contributors));
  for (size_t left_out : order) {
    const Pool::Member& member = pool.members[left_out];
    std::vector<TaskFeedback> rest;
    std::vector<const Vocabulary*> vocabularies;
    for (size_t m = 0; m < pool.members.size(); ++m) {
      if (m == left_out) continue;
      const Pool::Member& other = pool.members[m];
      rest.insert(rest.end(), pool.tasks.begin() + other.first_task,
                  pool.tasks.begin() + other.first_task + other.tasks);
      vocabularies.push_back(&other.vocabulary);
    }
    const Vocabulary vocabulary = UnionVocabulary(vocabularies);
    ASSIGN_OR_RETURN(const std::vector<Datapoint> datapoints,
                     ExpandForTraining(rest, vocabulary));
    ASSIGN_OR_RETURN(
        std::unique_ptr<ModelTrainer> trainer,
        ModelTrainer::Create(options_.config, vocabulary, embedder));
    RETURN_IF_ERROR(trainer->Train(datapoints, scores).status());
    ASSIGN_OR_RETURN(std::unique_ptr<const ServedModel> served,
                     ServedModel::FromSnapshot(trainer->snapshot(), nullptr));
    const std::vector<TaskFeedback> own(
        pool.tasks.begin() + member.first_task,
        pool.tasks.begin() + member.first_task + member.tasks);
    ASSIGN_OR_RETURN(const std::vector<Datapoint> replay,
                     PromotionCheck::ReplayPoints(own, member.vocabulary));
    ASSIGN_OR_RETURN(
        const ReplayFigures answered,
        PromotionCheck::Replay(*served, replay, member.vocabulary, scores));
    figures[member.user_id] = answered;
  }
  return figures;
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
  std::vector<std::string> user_ids;
  for (const Pool::Member& member : pool.members) {
    user_ids.push_back(member.user_id);
  }
  const std::shared_ptr<const ServingModel> current = serving();
  const ContributorRecord before_record =
      DecodeContributors(current == nullptr ? "" : current->meta.contributors);
  ASSIGN_OR_RETURN(
      const auto left_out,
      LeftOutFigures(pool, scores, *embedder, [&](const std::string& id) {
        auto it = before_record.figures.find(Digest(before_record.salt, id));
        return it != before_record.figures.end() && it->second.has_value();
      }));
  record.meta.contributors = EncodeContributors(user_ids, left_out);
  for (const auto& [user_id, figures] : left_out) {
    record.meta.replay += figures;
  }
  if (current != nullptr) {
    // Compared on the contributors both were judged on: each prior trained
    // without them, answering them.
    ReplayFigures before, after;
    bool all_still_in = !before_record.salt.empty();
    absl::flat_hash_set<std::string> present;
    for (const std::string& id : user_ids) {
      present.insert(Digest(before_record.salt, id));
    }
    for (const auto& [digest, figures] : before_record.figures) {
      all_still_in = all_still_in && present.contains(digest);
    }
    for (const auto& [user_id, figures] : left_out) {
      auto it = before_record.figures.find(Digest(before_record.salt, user_id));
      if (it == before_record.figures.end() || !it->second.has_value()) {
        continue;
      }
      before += *it->second;
      after += figures;
    }
    record.meta.baseline =
        absl::StrCat("prior version ", current->meta.version);
    if (before.points > 0) {
      record.meta.replay = after;
      record.meta.baseline_replay = before;
    }
    std::string reason;
    if (after.points > 0 && before.points > 0) {
      if (after.accuracy() < before.accuracy() - options_.tolerance - 1e-12) {
        reason = absl::StrFormat(
            "on contributors left out of it, its accuracy %.3f is more than "
            "%.3f below the serving prior's %.3f on them",
            after.accuracy(), options_.tolerance, before.accuracy());
      } else if (after.prohibited_rate() >
                 before.prohibited_rate() + options_.tolerance + 1e-12) {
        reason = absl::StrFormat(
            "on contributors left out of it, it acts where they said no "
            "action at a rate of %.3f, more than %.3f above the serving "
            "prior's %.3f on them",
            after.prohibited_rate(), options_.tolerance,
            before.prohibited_rate());
      }
    }
    if (!reason.empty() && !all_still_in) {
      // Someone it learnt from revoked their consent (or was deleted): it
      // cannot stay, whatever the figures.
      Log(LogLevel::kWarning, "prior_guard_overruled",
          {{"reason",
            "a contributor of the serving prior no longer consents"}});
      reason.clear();
    }
    if (!reason.empty()) {
      trained_fingerprint_ = pool.fingerprint.value();
      trained_contributors_ = pool.contributors;
      Log(LogLevel::kWarning, "prior_not_promoted",
          {{"serving_version", std::to_string(current->meta.version)},
           {"reason", reason}});
      TrainingOutcome kept = UnchangedOutcome(current->meta);
      kept.unchanged = false;
      kept.meta = record.meta;
      kept.meta.promoted = false;
      kept.meta.rejection_reason = reason;
      kept.contributors = pool.contributors;
      kept.report = report;
      kept.duration_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
      return kept;
    }
  }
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
  outcome.meta = record.meta;
  outcome.duration_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  Log(LogLevel::kInfo, "prior_trained",
      {{"version", std::to_string(record.meta.version)},
       {"contributors", std::to_string(pool.contributors)},
       {"feedback", std::to_string(outcome.feedback_count)},
       {"datapoints", std::to_string(report.datapoints)},
       {"left_out_accuracy", std::to_string(record.meta.replay.accuracy())},
       {"ms", std::to_string(static_cast<int64_t>(outcome.duration_ms))}});
  return outcome;
}

}  // namespace taaco
