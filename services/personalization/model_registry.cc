#include "services/personalization/model_registry.h"

#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"

namespace taaco {

ModelRegistry::ModelRegistry(
    ModelStore* store, size_t capacity,
    std::function<void(const std::string& user_id)> on_corrupt_model,
    absl::Duration verify_interval)
    : store_(store),
      capacity_(std::max<size_t>(1, capacity)),
      verify_interval_(verify_interval),
      on_corrupt_model_(std::move(on_corrupt_model)) {}

struct ModelRegistry::PendingLoad {
  absl::Notification done;
  absl::StatusOr<std::shared_ptr<const ServingModel>> result =
      absl::UnknownError("loading");
};

absl::StatusOr<std::shared_ptr<const ServingModel>> ModelRegistry::Get(
    const std::string& user_id) {
  uint64_t removals = 0;
  std::shared_ptr<PendingLoad> pending;
  bool load_here = false;
  std::shared_ptr<const ServingModel> unverified;
  {
    absl::MutexLock lock(&mutex_);
    auto it = entries_.find(user_id);
    if (it != entries_.end()) {
      recency_.splice(recency_.begin(), recency_, it->second.position);
      if (!store_->shared() || it->second.model->meta.older_than_stored ||
          absl::Now() - it->second.verified_at < verify_interval_) {
        return it->second.model;
      }
      unverified = it->second.model;
    }
  }
  if (unverified != nullptr) {
    // Another replica may have trained or deleted this user's model.
    absl::StatusOr<ServingVersion> newest = store_->ServingOf(user_id);
    if (!newest.ok()) return unverified;  // the store is down: keep serving
    absl::MutexLock lock(&mutex_);
    auto it = entries_.find(user_id);
    if (newest->version == unverified->meta.version) {
      if (it != entries_.end() && it->second.model == unverified) {
        it->second.verified_at = absl::Now();
      }
      return unverified;
    }
    if (it != entries_.end() && it->second.model == unverified) {
      ++removals_;  // a load in progress must not put the old one back
      recency_.erase(it->second.position);
      entries_.erase(it);
    }
  }
  {
    absl::MutexLock lock(&mutex_);
    auto it = entries_.find(user_id);
    if (it != entries_.end()) {
      recency_.splice(recency_.begin(), recency_, it->second.position);
      return it->second.model;
    }
    // Concurrent first Predicts of one user share one load.
    std::shared_ptr<PendingLoad>& loading = loading_[user_id];
    if (loading == nullptr) {
      loading = std::make_shared<PendingLoad>();
      load_here = true;
      removals = removals_;
      ++loads_;
    }
    pending = loading;
  }
  if (!load_here) {
    pending->done.WaitForNotification();
    return pending->result;
  }
  pending->result = LoadFromStore(user_id, removals);
  {
    absl::MutexLock lock(&mutex_);
    loading_.erase(user_id);
  }
  pending->done.Notify();
  return pending->result;
}

absl::StatusOr<std::shared_ptr<const ServingModel>>
ModelRegistry::LoadFromStore(const std::string& user_id, uint64_t removals) {
  // Outside the lock: deserializing takes a while and other users'
  // predictions must not wait for it. Newest version first; a corrupt one
  // gives way to the one before.
  std::shared_ptr<ServingModel> serving;
  bool skipped_newest = false;
  int64_t below = std::numeric_limits<int64_t>::max();
  while (serving == nullptr) {
    absl::StatusOr<std::optional<ModelRecord>> record =
        store_->Serving(user_id, below);
    if (!record.ok()) return record.status();
    if (!record->has_value()) {
      return skipped_newest
                 ? absl::DataLossError(absl::StrCat(
                       "the stored models of user ", user_id,
                       " cannot be loaded; their next training replaces them"))
                 : absl::NotFoundError(
                       absl::StrCat("user ", user_id, " has no model"));
    }
    absl::StatusOr<std::unique_ptr<const ServedModel>> model =
        ServedModel::Load((*record)->blob, nullptr);
    if (!model.ok()) {
      Log(LogLevel::kError, "corrupt_model",
          {{"user", LoggedUserId(user_id)},
           {"version", std::to_string((*record)->meta.version)},
           {"error", std::string(model.status().message())}});
      if (on_corrupt_model_) on_corrupt_model_(user_id);
      skipped_newest = true;
      below = (*record)->meta.version;
      continue;
    }
    ModelMeta meta = (*record)->meta;
    meta.older_than_stored = skipped_newest;
    serving = std::make_shared<ServingModel>(*std::move(model), meta);
  }
  {
    absl::MutexLock lock(&mutex_);
    if (removals_ == removals) {
      auto it = entries_.find(user_id);
      // An Install may have run meanwhile (it counts as a removal too).
      if (it != entries_.end()) return it->second.model;
      InsertLocked(user_id, serving);
      return serving;
    }
  }
  // A Remove or Install ran meanwhile (of this user or another: perhaps
  // deleting what was just loaded, or serving another version). Answer with
  // what is resident now, else with what the store serves now, kept only if
  // nothing changed again while the store was asked.
  uint64_t asked_at = 0;
  {
    absl::MutexLock lock(&mutex_);
    auto it = entries_.find(user_id);
    if (it != entries_.end()) return it->second.model;
    asked_at = removals_;
  }
  absl::StatusOr<ServingVersion> still = store_->ServingOf(user_id);
  if (!still.ok()) return still.status();
  if (still->version == 0) {
    return absl::NotFoundError(absl::StrCat("user ", user_id, " has no model"));
  }
  if (still->version != serving->meta.version &&
      !serving->meta.older_than_stored) {
    return absl::UnavailableError(
        "the user's model changed while it loaded; retry");
  }
  absl::MutexLock lock(&mutex_);
  auto it = entries_.find(user_id);
  if (it != entries_.end()) return it->second.model;
  if (removals_ == asked_at) InsertLocked(user_id, serving);
  return serving;
}

void ModelRegistry::InsertLocked(const std::string& user_id,
                                 std::shared_ptr<const ServingModel> model) {
  auto it = entries_.find(user_id);
  if (it != entries_.end()) {
    it->second.model = std::move(model);
    it->second.verified_at = absl::Now();
    recency_.splice(recency_.begin(), recency_, it->second.position);
    return;
  }
  recency_.push_front(user_id);
  entries_[user_id] = Entry{std::move(model), recency_.begin(), absl::Now()};
  while (entries_.size() > capacity_) {
    entries_.erase(recency_.back());
    recency_.pop_back();
  }
}

void ModelRegistry::Install(const std::string& user_id,
                            std::shared_ptr<const ServingModel> model) {
  absl::MutexLock lock(&mutex_);
  ++removals_;  // a load in progress must not replace it
  InsertLocked(user_id, std::move(model));
}

void ModelRegistry::Remove(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  ++removals_;
  auto it = entries_.find(user_id);
  if (it == entries_.end()) return;
  recency_.erase(it->second.position);
  entries_.erase(it);
}

}  // namespace taaco
