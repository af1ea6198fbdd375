#ifndef TAACO_SERVICES_PERSONALIZATION_POPULATION_PRIOR_H_
#define TAACO_SERVICES_PERSONALIZATION_POPULATION_PRIOR_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_snapshot.h"
#include "services/personalization/model_registry.h"
#include "services/personalization/model_store.h"
#include "services/personalization/training_outcome.h"
#include "services/personalization/training_sources.h"

namespace taaco {

// The population prior: one model trained on the pooled feedback of every
// user who consents (feedback-ingest keeps the consent), under the union of
// their vocabularies. It answers users who have no model of their own yet,
// and user models start from its weights. Stored as versions of
// ModelStore::kPriorOwner like any user's model. Thread-safe.
class PopulationPrior {
 public:
  struct Options {
    ModelConfig config = ModelConfig::Default();
    // Pooled feedback records at most: contributors (in user id order) that
    // would pass it are left out of that training, so that one training's
    // cost stays bounded however many people consent.
    int max_feedback = 4000;
    // The guard (Train): contributors whose feedback is left out of a
    // training of the prior in turn, at most (0: no guard), and how far
    // the new prior's figures may fall behind the serving one's.
    int check_contributors = 4;
    double tolerance = 0.02;
  };

  // `install_mutex` is held while a prior is stored or removed. Every
  // pointer must outlive this object.
  PopulationPrior(Options options, FeedbackSource* feedback,
                  ScoreSource* scores, ModelStore* store,
                  absl::Mutex* install_mutex);

  // Loads the newest stored prior; none stored is not an error.
  absl::Status LoadStored();

  // Trains the prior from the feedback of every consenting user, unless it
  // was trained from exactly that feedback already. With no consenting
  // user left (every consent revoked), the prior is deleted: no feedback of
  // a user who revoked stays in it.
  //
  // The guard: up to `check_contributors` contributors (all if there are
  // that few, else those a fixed hash of their ids ranks first) are each
  // left out of a training of the prior's configuration on the rest, which
  // then answers the left-out contributor's feedback (each task's latest,
  // complete states, as PromotionCheck replays). Those figures are stored
  // with the prior. A new prior replaces the serving one only if its
  // accuracy there is at most `tolerance` below the serving prior's own
  // and its prohibited-task rate at most `tolerance` above; otherwise the
  // serving prior stays and the outcome says why, unless a contributor of
  // the serving prior no longer consents (then it must go). Cost: up to
  // `check_contributors` more trainings per prior training, each of at
  // most `max_feedback` records.
  absl::StatusOr<TrainingOutcome> Train();

  // The prior as it answers Predict; null if there is none.
  std::shared_ptr<const ServingModel> serving() const;
  // Its weights, for user models to start from; null if there is none.
  std::shared_ptr<const ModelSnapshot> snapshot() const;

 private:
  struct Pool;
  absl::StatusOr<Pool> ReadPool();
  // The guard's figures for a prior trained on `pool`, by left-out
  // contributor (none: fewer than two contributors); those for whom
  // `judged_before` holds are left out first.
  absl::StatusOr<absl::flat_hash_map<std::string, ReplayFigures>>
  LeftOutFigures(
      const Pool& pool, const ConceptScoreTable& scores,
      const TextEmbedder& embedder,
      const std::function<bool(const std::string&)>& judged_before) const;
  // Loads the store's newest prior if it is not the one held (none: holds
  // none).
  absl::Status RefreshFromStore() const;
  // With a store other replicas write: RefreshFromStore when the store's
  // newest version changed, checked at most once a second.
  void RefreshIfShared() const;
  absl::StatusOr<TrainingOutcome> Remove();

  const Options options_;
  FeedbackSource* feedback_;
  ScoreSource* scores_;
  ModelStore* store_;
  absl::Mutex* install_mutex_;
  // One training at a time (the training queue runs one, but an operator's
  // call and the schedule may both ask).
  absl::Mutex train_mutex_;
  mutable absl::Mutex mutex_;
  // Mutable: readers refresh them from the store (RefreshIfShared).
  mutable std::shared_ptr<const ServingModel> serving_ ABSL_GUARDED_BY(mutex_);
  mutable std::shared_ptr<const ModelSnapshot> snapshot_
      ABSL_GUARDED_BY(mutex_);
  mutable absl::Time checked_at_ ABSL_GUARDED_BY(mutex_) = absl::InfinitePast();
  // What the current prior was trained from (users, feedback ids,
  // vocabularies, configuration), and by how many users.
  std::optional<uint64_t> trained_fingerprint_ ABSL_GUARDED_BY(train_mutex_);
  int trained_contributors_ ABSL_GUARDED_BY(train_mutex_) = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_POPULATION_PRIOR_H_
