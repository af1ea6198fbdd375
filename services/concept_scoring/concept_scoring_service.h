#ifndef TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/audit/audit_log.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/llm/openai_client.h"
#include "common/metrics/scrape_time_metrics.h"
#include "common/server/authorized_service.h"
#include "common/util/token_bucket.h"
#include "services/concept_scoring/llm_scorer.h"
#include "services/concept_scoring/score_cache.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {

struct ConceptScoringOptions {
  // Chat-completions endpoint for misses; empty = offline (estimates).
  OpenAiClientOptions llm;
  int llm_concurrency = 64;
  int llm_parse_attempts = 2;
  // Embeddings endpoint; empty = the embedded hashed n-gram embedder.
  OpenAiClientOptions embed;
  // Scorers whose cached entries are also served as hits (after the active
  // LLM scorer), e.g. the imported GPT-4 ratings. Each result names its
  // scorer, so nothing is passed off as another model's answer.
  std::vector<std::string> trusted_scorers = {"gpt-4 (dataset)"};
  // Rebuild the estimator's index once this many ratings were written.
  int estimator_rebuild_every = 256;
  // The estimator indexes at most this many ratings (those of the trusted
  // scorers first, then the newest), whatever the cache grows to.
  int64_t estimator_max_ratings = 200000;
  // Pairs not in the cache one caller may have asked of the LLM per
  // minute (the burst is a minute's worth); beyond it Score fails with
  // RESOURCE_EXHAUSTED and the delay to retry after. Callers are told
  // apart by CallerOf (common/server/caller_identity.h).
  double new_pairs_per_minute_per_caller = 3000;
  // ImportScores may write under the dataset's scorer or the live LLM's
  // only if this is set: otherwise any caller could rewrite the ratings
  // every user's model is built on.
  bool allow_reserved_score_import = false;
};

// The commonsense step as a service: scores from the SQLite cache, the LLM
// on a miss, the estimator offline; embeddings for concept texts.
class ConceptScoringService final : public v1::ConceptScoring::Service,
                                    public AuthorizedService {
 public:
  static constexpr char kDatasetScorer[] = "gpt-4 (dataset)";

  ConceptScoringService(ConceptScoringOptions options,
                        std::unique_ptr<ScoreCache> cache);

  grpc::Status Score(grpc::ServerContext* context,
                     const v1::ScoreRequest* request,
                     v1::ScoreResponse* response) override;
  grpc::Status Embed(grpc::ServerContext* context,
                     const v1::EmbedRequest* request,
                     v1::EmbedResponse* response) override;
  grpc::Status ImportScores(grpc::ServerContext* context,
                            const v1::ImportScoresRequest* request,
                            v1::ImportScoresResponse* response) override;
  grpc::Status GetStats(grpc::ServerContext* context,
                        const v1::GetStatsRequest* request,
                        v1::GetStatsResponse* response) override;
  grpc::Status ListAuditEvents(grpc::ServerContext* context,
                               const v1::ListAuditEventsRequest* request,
                               v1::ListAuditEventsResponse* response) override;

  // This service's audit log, for ListAuditEvents; set before serving.
  void set_audit_log(AuditLog* log) { audit_log_ = log; }

  // Imports the dataset's concept_scores/{type}.jsonl files from `dir` under
  // kDatasetScorer (idempotent).
  absl::StatusOr<ScoreCache::ImportCounts> ImportDirectory(
      const std::string& dir);

  // The scorer misses are asked of: the LLM's, or "estimator" offline.
  std::string active_scorer() const;
  ScoreCache& cache() { return *cache_; }

  // No LLM request starts from now on; Score calls waiting for one end
  // (at SIGTERM, before the server drains).
  void Shutdown();

 private:
  AuditLog* audit_log_ = nullptr;
  absl::StatusOr<ScoreCache::ImportCounts> ImportRatings(
      const std::vector<CachedRating>& ratings);
  std::shared_ptr<const ScoreEstimator> CurrentEstimator();
  void RebuildEstimator();
  // Fills the results at `misses` with estimates (offline, or cache_only
  // requests); each distinct component is compared with the index once.
  void FillEstimates(const std::vector<int>& misses,
                     const std::vector<ComponentType>& types,
                     const std::vector<std::string>& components,
                     const std::vector<std::string>& concepts,
                     v1::ScoreResponse* response);

  void RegisterMetrics();

  ConceptScoringOptions options_;
  std::unique_ptr<ScoreCache> cache_;
  HashedNgramEmbedder hashed_embedder_;  // Embed's offline answer
  std::unique_ptr<LlmScorer> llm_;
  std::unique_ptr<OpenAiClient> remote_embedder_;
  std::vector<std::string> hit_scorers_;

  absl::Mutex estimator_mutex_;
  std::shared_ptr<const ScoreEstimator> estimator_
      ABSL_GUARDED_BY(estimator_mutex_);
  int64_t estimator_built_at_writes_ ABSL_GUARDED_BY(estimator_mutex_) = -1;
  KeyedTokenBuckets new_pair_quota_;

  std::atomic<int64_t> queries_{0};
  std::atomic<int64_t> cache_hits_{0};
  std::atomic<int64_t> estimated_{0};
  std::atomic<int64_t> score_calls_{0};
  std::atomic<int64_t> score_micros_{0};
  // Last: removed from scrapes before what they read is destroyed.
  std::vector<metrics::ScrapeTimeMetrics::Handle> scrape_metrics_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
