#include "services/concept_scoring/concept_scoring_service.h"

#include <filesystem>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/server/audit_listing.h"
#include "common/server/caller_identity.h"
#include "common/util/file_contents.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/text_normalization.h"

namespace taaco {

ConceptScoringService::ConceptScoringService(ConceptScoringOptions options,
                                             std::unique_ptr<ScoreCache> cache)
    : WithRequestSizeLimits(v1::ConceptScoring::service_full_name()),
      options_(std::move(options)),
      cache_(std::move(cache)),
      scorer_(options_, cache_.get()),
      embedder_(options_.embed, cache_.get()) {
  LimitRequestBytes("GetStats", limits::kSmallRequestBytes,
                    &ConceptScoringService::GetStats);
  LimitRequestBytes("ListAuditEvents", limits::kSmallRequestBytes,
                    &ConceptScoringService::ListAuditEvents);
  RegisterMetrics();
}

void ConceptScoringService::RegisterMetrics() {
  using prometheus::MetricType;
  auto& scrape = *metrics::ScrapeTimeMetrics::Get();
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_cache_hits_total", "Score queries answered from the cache",
      MetricType::Counter, {},
      [this] { return static_cast<double>(scorer_.counts().cache_hits); }));
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_cache_misses_total",
      "Score queries the cache did not hold (rated by the LLM or estimated)",
      MetricType::Counter, {}, [this] {
        const PairScorer::Counts counts = scorer_.counts();
        return static_cast<double>(counts.queries - counts.cache_hits);
      }));
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_estimated_total", "Score queries answered by the estimator",
      MetricType::Counter, {},
      [this] { return static_cast<double>(scorer_.counts().estimated); }));
  scrape_metrics_.push_back(
      scrape.Add("taaco_score_cache_entries",
                 "Ratings in the cache, over all scorers", MetricType::Gauge,
                 {}, [this] { return static_cast<double>(cache_->size()); }));
  const LlmScorer* llm = scorer_.llm();
  if (llm == nullptr) return;
  // Calls that got a rating, calls that gave up after every retry, and the
  // HTTP requests that were retries.
  const std::pair<const char*, int64_t OpenAiClientStats::*> outcomes[] = {
      {"success", &OpenAiClientStats::successes},
      {"failure", &OpenAiClientStats::failures},
      {"retry", &OpenAiClientStats::retries}};
  for (const auto& [outcome, field] : outcomes) {
    scrape_metrics_.push_back(scrape.Add(
        "taaco_llm_requests_total",
        "LLM rating calls by outcome (success, failure after all retries) "
        "and the retried HTTP requests (retry)",
        MetricType::Counter, {{"outcome", outcome}}, [llm, field = field] {
          return static_cast<double>(llm->client_stats().*field);
        }));
  }
}

void ConceptScoringService::Shutdown() { scorer_.Shutdown(); }

grpc::Status ConceptScoringService::Score(grpc::ServerContext* context,
                                          const v1::ScoreRequest* request,
                                          v1::ScoreResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kScore, ""));
    const absl::Time start = absl::Now();
    ASSIGN_OR_RETURN(const std::vector<ConceptPair> pairs,
                     ValidateScoreQueries(request->queries()));
    for (const v1::ScoreQuery& query : request->queries())
      *response->add_results()->mutable_query() = query;
    absl::Duration retry_after;
    const absl::Status scored =
        scorer_.Score(pairs,
                      {CallerOf(*context), request->cache_only(),
                       [context] { return context->IsCancelled(); }},
                      *response->mutable_results(), retry_after);
    if (absl::IsResourceExhausted(scored)) {
      context->AddTrailingMetadata(
          "retry-after-ms",
          std::to_string(absl::ToInt64Milliseconds(retry_after)));
      response->Clear();
    }
    RETURN_IF_ERROR(scored);
    score_calls_.fetch_add(1, std::memory_order_relaxed);
    score_micros_.fetch_add(absl::ToInt64Microseconds(absl::Now() - start),
                            std::memory_order_relaxed);
    return absl::OkStatus();
  }());
}

grpc::Status ConceptScoringService::Embed(grpc::ServerContext* context,
                                          const v1::EmbedRequest* request,
                                          v1::EmbedResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kEmbed, ""));
    RETURN_IF_ERROR(ValidateEmbedTexts(request->texts()));
    return embedder_.Embed(request->texts(), *response);
  }());
}

absl::StatusOr<ScoreCache::ImportCounts> ConceptScoringService::ImportRatings(
    const std::vector<CachedRating>& ratings) {
  absl::StatusOr<ScoreCache::ImportCounts> counts = cache_->Import(ratings);
  if (counts.ok() && counts->written > 0) scorer_.RatingsWritten();
  return counts;
}

grpc::Status ConceptScoringService::ImportScores(
    grpc::ServerContext* context, const v1::ImportScoresRequest* request,
    v1::ImportScoresResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kImportScores, ""));
    RETURN_IF_ERROR(ValidateText(request->scorer(), "scorer"));
    const std::string scorer = NormalizeText(request->scorer());
    const LlmScorer* llm = scorer_.llm();
    if (!options_.allow_reserved_score_import &&
        (scorer == NormalizeText(kDatasetScorer) ||
         (llm != nullptr && scorer == NormalizeText(llm->scorer())))) {
      return absl::Status(
          absl::StatusCode::kPermissionDenied,
          absl::StrCat("scorer: \"", request->scorer(),
                       "\" is written only by this service itself (start "
                       "it with --allow_reserved_score_import to import "
                       "under it)"));
    }
    ASSIGN_OR_RETURN(const std::vector<ConceptPair> pairs,
                     ValidateScoreRecords(request->records()));
    // The dataset's scorer keeps its one spelling; others are kept as sent.
    const std::string stored_scorer = scorer == NormalizeText(kDatasetScorer)
                                          ? std::string(kDatasetScorer)
                                          : request->scorer();
    std::vector<CachedRating> ratings;
    ratings.reserve(pairs.size());
    for (size_t i = 0; i < pairs.size(); ++i) {
      ratings.push_back({pairs[i].type, pairs[i].item, pairs[i].concept_text,
                         stored_scorer, request->records(i).rating()});
    }
    ASSIGN_OR_RETURN(const ScoreCache::ImportCounts counts,
                     ImportRatings(ratings));
    response->set_written(counts.written);
    response->set_unchanged(counts.unchanged);
    return absl::OkStatus();
  }());
}

absl::StatusOr<ScoreCache::ImportCounts> ConceptScoringService::ImportDirectory(
    const std::string& dir) {
  std::vector<CachedRating> ratings;
  for (ComponentType type : kAllComponentTypes) {
    const std::string path = (std::filesystem::path(dir) /
                              absl::StrCat(ComponentTypeName(type), ".jsonl"))
                                 .string();
    if (!std::filesystem::exists(path)) continue;
    absl::StatusOr<std::string> text = ReadFileToString(path);
    if (!text.ok()) return text.status();
    absl::StatusOr<std::vector<RatingRecord>> records =
        ParseRatingsJsonl(type, *text);
    if (!records.ok()) {
      return absl::Status(records.status().code(),
                          absl::StrCat(path, ": ", records.status().message()));
    }
    for (RatingRecord& record : *records) {
      ratings.push_back({type, NormalizeText(record.item),
                         NormalizeText(record.concept_text), kDatasetScorer,
                         record.rating});
    }
  }
  if (ratings.empty()) {
    return absl::NotFoundError(
        absl::StrCat("no {action,activity,object,location}.jsonl in ", dir));
  }
  return ImportRatings(ratings);
}

grpc::Status ConceptScoringService::GetStats(
    grpc::ServerContext* context, const v1::GetStatsRequest* /*request*/,
    v1::GetStatsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetStats, ""));
    const PairScorer::Counts counts = scorer_.counts();
    const int64_t queries = counts.queries;
    const int64_t hits = counts.cache_hits;
    response->set_cache_entries(cache_->size());
    response->set_embedding_entries(cache_->embedding_count());
    response->set_queries(queries);
    response->set_cache_hits(hits);
    response->set_hit_rate(queries > 0 ? static_cast<double>(hits) / queries
                                       : 0);
    response->set_estimated(counts.estimated);
    if (const LlmScorer* llm = scorer_.llm(); llm != nullptr) {
      const OpenAiClientStats stats = llm->client_stats();
      response->set_llm_requests(stats.requests);
      response->set_llm_retries(stats.retries);
      response->set_llm_failures(stats.failures);
      response->set_llm_mean_latency_ms(
          stats.successes > 0 ? stats.total_latency_ms / stats.successes : 0);
    }
    const int64_t calls = score_calls_.load();
    response->set_score_mean_latency_us(
        calls > 0 ? static_cast<double>(score_micros_.load()) / calls : 0);
    response->set_active_scorer(active_scorer());
    return absl::OkStatus();
  }());
}

grpc::Status ConceptScoringService::ListAuditEvents(
    grpc::ServerContext* context, const v1::ListAuditEventsRequest* request,
    v1::ListAuditEventsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(
        AuthorizeCall(*context, auth::methods::kListScoringAuditEvents, ""));
    return taaco::ListAuditEvents(audit_log_, *request, response);
  }());
}

}  // namespace taaco
