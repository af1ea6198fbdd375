#ifndef TAACO_SERVICES_PERSONALIZATION_MODEL_REGISTRY_H_
#define TAACO_SERVICES_PERSONALIZATION_MODEL_REGISTRY_H_

#include <functional>
#include <list>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "common/core/domain/state_variable_index.h"
#include "common/core/model/served_model.h"
#include "services/personalization/model_store.h"
#include "services/personalization/score_fetcher.h"

namespace taaco {

// A deserialized model ready to answer, with its metadata. Immutable:
// Predict calls share it across threads; a retrain installs a new one.
struct ServingModel {
  ServingModel(std::unique_ptr<const ServedModel> model, ModelMeta meta)
      : model(std::move(model)),
        meta(std::move(meta)),
        concept_keys(*this->model),
        state_index(this->model->vocabulary()) {}

  const std::unique_ptr<const ServedModel> model;
  const ModelMeta meta;
  // Lookups for `model`'s vocabulary, prepared once for every Predict.
  const ScoreFetcher::ConceptKeys concept_keys;
  const StateVariableIndex state_index;
};

// Users' serving models: an LRU of at most `capacity` in memory, the rest
// loaded on demand from the ModelStore. Install swaps a user's model
// atomically; callers holding the old one finish with it. A stored version
// that cannot be loaded (a corrupt blob) is skipped for the one before it,
// logged, and reported to `on_corrupt_model` (health). A Remove or Install
// that overtakes a load in progress wins: the loaded model is not kept (an
// Install may serve an older version: a rollback). When the store is
// shared with other replicas, a resident model is checked against the
// store's serving version at most every `verify_interval` (one indexed
// query), so a version promoted, rolled back or deleted elsewhere is served
// within it.
class ModelRegistry {
 public:
  ModelRegistry(ModelStore* store, size_t capacity,
                std::function<void(const std::string& user_id)>
                    on_corrupt_model = nullptr,
                absl::Duration verify_interval = absl::Milliseconds(500));

  // The user's serving model; NOT_FOUND if they have none.
  absl::StatusOr<std::shared_ptr<const ServingModel>> Get(
      const std::string& user_id);
  void Install(const std::string& user_id,
               std::shared_ptr<const ServingModel> model);
  void Remove(const std::string& user_id);

  // Models in memory now.
  size_t resident() const {
    absl::MutexLock lock(&mutex_);
    return entries_.size();
  }

  // Loads from the store started so far (each serves every concurrent Get
  // of its user).
  uint64_t loads() const {
    absl::MutexLock lock(&mutex_);
    return loads_;
  }

 private:
  struct PendingLoad;
  struct Entry {
    std::shared_ptr<const ServingModel> model;
    std::list<std::string>::iterator position;
    absl::Time verified_at;  // last found to be the store's newest
  };
  // The user's serving model from the store (the newest promoted one
  // below it if its blob is corrupt), kept unless a Remove or Install ran
  // since `removals` was read.
  absl::StatusOr<std::shared_ptr<const ServingModel>> LoadFromStore(
      const std::string& user_id, uint64_t removals);
  void InsertLocked(const std::string& user_id,
                    std::shared_ptr<const ServingModel> model)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  ModelStore* store_;
  size_t capacity_;
  const absl::Duration verify_interval_;
  std::function<void(const std::string&)> on_corrupt_model_;
  mutable absl::Mutex mutex_;
  // Counts Remove and Install calls, so that a load that started before
  // one does not put back what it removed or replaced.
  uint64_t removals_ ABSL_GUARDED_BY(mutex_) = 0;
  std::list<std::string> recency_ ABSL_GUARDED_BY(mutex_);  // most recent first
  absl::flat_hash_map<std::string, Entry> entries_ ABSL_GUARDED_BY(mutex_);
  absl::flat_hash_map<std::string, std::shared_ptr<PendingLoad>> loading_
      ABSL_GUARDED_BY(mutex_);
  uint64_t loads_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_MODEL_REGISTRY_H_
