#ifndef TAACO_SERVICES_PERSONALIZATION_SCORE_FETCHER_H_
#define TAACO_SERVICES_PERSONALIZATION_SCORE_FETCHER_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/served_model.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {

// Concept scores from the concept-scoring service, one batched call per
// need. Rated scores (cache or LLM) are immutable for a scorer, so they are
// also kept in a bounded local map: a warm Predict makes no scoring call.
// Estimates are never kept (a later LLM answer must replace them).
class ScoreFetcher {
 public:
  ScoreFetcher(v1::ConceptScoring::StubInterface* stub, absl::Duration deadline,
               size_t max_local_entries = 1 << 20);

  struct Scores {
    std::vector<double> in_order;  // parallel to the pairs asked for
    bool any_estimated = false;
    // Parallel to in_order once any score is estimated (empty before): each
    // estimate's uncertainty in [0, 1], 0 for rated scores.
    std::vector<double> uncertainty;
    // Records that the score at `slot` is an estimate this uncertain.
    void MarkEstimated(size_t slot, double estimate_uncertainty);
    // The same as a table, for training.
    ConceptScoreTable Table(const std::vector<ConceptPair>& pairs) const;
  };
  // Scores for every pair. Pairs the LLM failed on are estimated instead
  // (and flagged). UNAVAILABLE when concept-scoring cannot be reached.
  absl::StatusOr<Scores> Fetch(const std::vector<ConceptPair>& pairs,
                               bool cache_only);

  // A model's concepts as ids, normalized and interned once when the model
  // is loaded, so that a warm Predict normalizes and hashes only the task's
  // few items.
  class ConceptKeys {
   public:
    ConceptKeys() = default;
    // Empty for a model that does not use concepts; `model` must outlive it.
    explicit ConceptKeys(const ServedModel& model);

   private:
    friend class ScoreFetcher;
    const Vocabulary* vocabulary_ = nullptr;
    // Per component type, each concept's ConceptIds id, in vocabulary order.
    std::array<std::vector<uint32_t>, kNumComponentTypes> ids_;
  };
  // The same as Fetch(model.RequiredScores(task)), in that order.
  absl::StatusOr<Scores> FetchForTask(const Task& task,
                                      const ConceptKeys& concepts,
                                      bool cache_only);

  // FetchForTask in two steps, so that a caller can tell a task it can
  // answer at once from one that needs concept-scoring (and maybe an LLM,
  // for seconds) before it commits a thread to it.
  struct TaskScores {
    Scores scores;  // the pairs not found locally hold 0 until fetched
    std::vector<ConceptPair> missing;
    std::vector<size_t> slots;  // of the missing pairs in scores.in_order
    bool complete() const { return missing.empty(); }
  };
  // The task's pairs from the local map; no remote call.
  TaskScores LookUpTask(const Task& task, const ConceptKeys& concepts);
  // Fetches what LookUpTask did not find; `partial` is then complete.
  absl::Status FetchRest(TaskScores& partial, bool cache_only);
  // The same for several lookups at once (a PredictBatch's items): each
  // distinct missing pair is asked for once, in one batched call, so that a
  // cold routine waits for one round of LLM calls instead of one per item.
  absl::Status FetchRest(absl::Span<TaskScores* const> partials,
                         bool cache_only);

 private:
  // The local map's key of an item: its type and normalized text.
  static void AppendItemKey(ComponentType type, absl::string_view item,
                            std::string& key);
  // A pair's item key and normalized concept text, the parts the local map
  // is keyed by (the concept through its ConceptIds id).
  static void PairKeyParts(const ConceptPair& pair, std::string& item_key,
                           std::string& concept_text);
  // Asks concept-scoring for `pairs` and fills out.in_order[slots[i]] with
  // pair i's score; `estimated`, if given, gets true at the slots of the
  // pairs that were estimated.
  absl::Status FetchRemote(const std::vector<ConceptPair>& pairs,
                           const std::vector<size_t>& slots, bool cache_only,
                           Scores& out, std::vector<bool>* estimated);
  // Fetches the pairs that were not found locally (slots as above), in
  // batches concept-scoring accepts.
  absl::Status FetchMissing(const std::vector<ConceptPair>& pairs,
                            const std::vector<size_t>& slots, bool cache_only,
                            Scores& out,
                            std::vector<bool>* estimated = nullptr);
  v1::ConceptScoring::StubInterface* stub_;
  absl::Duration deadline_;
  size_t max_local_entries_;
  // One rated pair for the local map: its item's key and concept id.
  struct RatedPair {
    std::string item_key;
    uint32_t concept_id;
    double score;
  };
  void RememberLocally(std::vector<RatedPair> rated);

  // One item's rated scores by concept id.
  using ItemScores = absl::flat_hash_map<uint32_t, double>;
  // The item's scores in the local map, or null.
  const ItemScores* FindItemLocked(const std::string& item_key) const
      ABSL_SHARED_LOCKS_REQUIRED(mutex_);
  // The concept's score among an item's (which may be null), or null.
  static const double* FindInItem(const ItemScores* item, uint32_t concept_id);

  absl::Mutex mutex_;
  // Rated scores by item (AppendItemKey), then by concept id: a task's
  // pairs share a few items, so a lookup hashes each item's text once.
  absl::flat_hash_map<std::string, ItemScores> local_ ABSL_GUARDED_BY(mutex_);
  size_t local_pairs_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_SCORE_FETCHER_H_
