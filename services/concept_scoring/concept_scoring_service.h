#ifndef TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/audit/audit_log.h"
#include "common/core/domain/dataset_loader.h"
#include "common/llm/openai_client.h"
#include "common/metrics/scrape_time_metrics.h"
#include "common/server/authorized_service.h"
#include "common/server/size_limited_sync_method.h"
#include "services/concept_scoring/concept_scoring_options.h"
#include "services/concept_scoring/concept_text_embedder.h"
#include "services/concept_scoring/pair_scorer.h"
#include "services/concept_scoring/score_cache.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {

// The commonsense step as a service: scores from the SQLite cache, the LLM
// on a miss, the estimator offline; embeddings for concept texts.
class ConceptScoringService final
    : public WithRequestSizeLimits<v1::ConceptScoring::Service>,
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
  std::string active_scorer() const { return scorer_.active_scorer(); }
  ScoreCache& cache() { return *cache_; }

  // No LLM request starts from now on; Score calls waiting for one end
  // (at SIGTERM, before the server drains).
  void Shutdown();

 private:
  AuditLog* audit_log_ = nullptr;
  absl::StatusOr<ScoreCache::ImportCounts> ImportRatings(
      const std::vector<CachedRating>& ratings);
  void RegisterMetrics();

  ConceptScoringOptions options_;
  std::unique_ptr<ScoreCache> cache_;
  PairScorer scorer_;
  ConceptTextEmbedder embedder_;

  std::atomic<int64_t> score_calls_{0};
  std::atomic<int64_t> score_micros_{0};
  // Last: removed from scrapes before what they read is destroyed.
  std::vector<metrics::ScrapeTimeMetrics::Handle> scrape_metrics_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
