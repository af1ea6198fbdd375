#ifndef TAACO_SERVICES_CONCEPT_SCORING_PAIR_SCORER_H_
#define TAACO_SERVICES_CONCEPT_SCORING_PAIR_SCORER_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/domain/task_types.h"
#include "common/util/token_bucket.h"
#include "google/protobuf/repeated_ptr_field.h"
#include "services/concept_scoring/concept_scoring_options.h"
#include "services/concept_scoring/llm_scorer.h"
#include "services/concept_scoring/score_cache.h"
#include "taaco/v1/concept_scoring.pb.h"

namespace taaco {

// What Score does once a request is authorized and validated: each pair
// from the cache (the LLM's scorer first, then the trusted ones); the
// misses from the LLM, within the caller's quota of new pairs, or from the
// estimator offline and for cache-only calls. Thread-safe.
class PairScorer {
 public:
  // One caller's call.
  struct Call {
    // The quota's key (CallerOf).
    std::string caller;
    // Misses are estimated, never asked of the LLM.
    bool cache_only = false;
    // Polled while the LLM is asked: true once the caller gave up.
    std::function<bool()> cancelled = [] { return false; };
  };

  struct Counts {
    int64_t queries = 0;
    int64_t cache_hits = 0;
    int64_t estimated = 0;
  };

  // `cache` outlives this.
  PairScorer(const ConceptScoringOptions& options, ScoreCache* cache);

  // Fills results[i] (one per pair, already added by the caller) with the
  // score of pairs[i], whose texts are normalized. RESOURCE_EXHAUSTED, with
  // *retry_after set, when the caller's quota cannot cover the misses;
  // CANCELLED once the caller gave up. A pair the LLM failed on carries an
  // error of its own and the call still succeeds.
  absl::Status Score(
      const std::vector<ConceptPair>& pairs, const Call& call,
      google::protobuf::RepeatedPtrField<v1::ScoreResult>& results,
      absl::Duration& retry_after);

  // Ratings were written to the cache from outside (an import): the
  // estimator's index is rebuilt now rather than after more writes.
  void RatingsWritten() { RebuildEstimator(); }

  // The scorer misses are asked of: the LLM's, or "estimator" offline.
  std::string active_scorer() const;
  // The LLM, or null offline.
  const LlmScorer* llm() const { return llm_.get(); }
  Counts counts() const;

  // No LLM request starts from now on (at SIGTERM).
  void Shutdown();

 private:
  std::shared_ptr<const ScoreEstimator> CurrentEstimator();
  void RebuildEstimator();
  // Fills the results at `misses` with estimates; each distinct component
  // is compared with the index once.
  void FillEstimates(
      const std::vector<int>& misses, const std::vector<ConceptPair>& pairs,
      google::protobuf::RepeatedPtrField<v1::ScoreResult>& results);
  absl::Status AskLlm(
      const std::vector<int>& misses, const std::vector<ConceptPair>& pairs,
      const Call& call,
      google::protobuf::RepeatedPtrField<v1::ScoreResult>& results,
      absl::Duration& retry_after);

  const int estimator_rebuild_every_;
  const int64_t estimator_max_ratings_;
  const double new_pairs_per_minute_per_caller_;
  ScoreCache* const cache_;
  std::unique_ptr<LlmScorer> llm_;
  // Scorers whose cached ratings are hits, in order of preference.
  std::vector<std::string> hit_scorers_;
  KeyedTokenBuckets new_pair_quota_;

  absl::Mutex estimator_mutex_;
  std::shared_ptr<const ScoreEstimator> estimator_
      ABSL_GUARDED_BY(estimator_mutex_);
  int64_t estimator_built_at_writes_ ABSL_GUARDED_BY(estimator_mutex_) = -1;

  std::atomic<int64_t> queries_{0};
  std::atomic<int64_t> cache_hits_{0};
  std::atomic<int64_t> estimated_{0};
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_PAIR_SCORER_H_
