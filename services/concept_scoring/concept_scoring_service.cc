#include "services/concept_scoring/concept_scoring_service.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/auth/method_names.h"
#include "common/server/audit_listing.h"
#include "common/server/caller_identity.h"
#include "common/util/file_contents.h"
#include "common/util/printable_excerpt.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(message);
}

// Checks a text field (within the limit, non-empty once normalized) and
// stores its normalized form in `normalized`. Field names are built only on
// failure: this runs for every query of every Predict.
template <typename FieldName>
std::optional<absl::Status> CheckText(const std::string& text, FieldName field,
                                      size_t limit, std::string& normalized) {
  if (text.size() > limit) {
    return Invalid(absl::StrCat(field(), ": at most ", limit, " bytes, got ",
                                text.size()));
  }
  normalized = NormalizeText(text);
  if (normalized.empty())
    return Invalid(absl::StrCat(field(), ": must not be empty"));
  return std::nullopt;
}

template <typename FieldName>
std::optional<absl::Status> CheckText(const std::string& text, FieldName field,
                                      size_t limit) {
  std::string unused;
  return CheckText(text, field, limit, unused);
}

constexpr size_t kCallerErrorBytes = 96;

// What a caller learns of a failed rating: the status and the start of
// its message, printable, never the upstream reply at length (it may echo
// the prompt, or anything the endpoint chose to say).
std::string CallerFacingError(const absl::Status& status) {
  return absl::StrCat(absl::StatusCodeToString(status.code()), ": ",
                      PrintableExcerpt(status.message(), kCallerErrorBytes));
}

}  // namespace

ConceptScoringService::ConceptScoringService(ConceptScoringOptions options,
                                             std::unique_ptr<ScoreCache> cache)
    : options_(std::move(options)),
      cache_(std::move(cache)),
      new_pair_quota_(options_.new_pairs_per_minute_per_caller / 60.0,
                      options_.new_pairs_per_minute_per_caller,
                      /*max_keys=*/65536) {
  if (!options_.llm.base_url.empty()) {
    llm_ =
        std::make_unique<LlmScorer>(options_.llm, options_.llm_concurrency,
                                    options_.llm_parse_attempts, cache_.get());
    hit_scorers_.push_back(llm_->scorer());
  }
  for (const std::string& scorer : options_.trusted_scorers) {
    if (llm_ == nullptr || scorer != llm_->scorer())
      hit_scorers_.push_back(scorer);
  }
  if (!options_.embed.base_url.empty()) {
    remote_embedder_ = std::make_unique<OpenAiClient>(options_.embed);
  }
  RebuildEstimator();
  RegisterMetrics();
}

void ConceptScoringService::RegisterMetrics() {
  using prometheus::MetricType;
  auto& scrape = *metrics::ScrapeTimeMetrics::Get();
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_cache_hits_total", "Score queries answered from the cache",
      MetricType::Counter, {},
      [this] { return static_cast<double>(cache_hits_.load()); }));
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_cache_misses_total",
      "Score queries the cache did not hold (rated by the LLM or estimated)",
      MetricType::Counter, {}, [this] {
        return static_cast<double>(queries_.load() - cache_hits_.load());
      }));
  scrape_metrics_.push_back(scrape.Add(
      "taaco_score_estimated_total", "Score queries answered by the estimator",
      MetricType::Counter, {},
      [this] { return static_cast<double>(estimated_.load()); }));
  scrape_metrics_.push_back(
      scrape.Add("taaco_score_cache_entries",
                 "Ratings in the cache, over all scorers", MetricType::Gauge,
                 {}, [this] { return static_cast<double>(cache_->size()); }));
  if (llm_ == nullptr) return;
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
        MetricType::Counter, {{"outcome", outcome}}, [this, field = field] {
          return static_cast<double>(llm_->client_stats().*field);
        }));
  }
}

std::string ConceptScoringService::active_scorer() const {
  return llm_ != nullptr ? llm_->scorer() : "estimator";
}

void ConceptScoringService::Shutdown() {
  if (llm_ != nullptr) llm_->Shutdown();
}

void ConceptScoringService::RebuildEstimator() {
  auto estimator = std::make_shared<ScoreEstimator>();
  const int64_t writes = cache_->writes();
  absl::StatusOr<std::vector<CachedRating>> ratings =
      cache_->Snapshot(hit_scorers_, options_.estimator_max_ratings);
  if (!ratings.ok()) {
    // Keep estimating from the index there is; try again after more writes.
    Log(LogLevel::kWarning, "estimator_rebuild_failed",
        {{"error", std::string(ratings.status().message())}});
    absl::MutexLock lock(&estimator_mutex_);
    if (estimator_ == nullptr) estimator_ = std::move(estimator);
    estimator_built_at_writes_ = writes;
    return;
  }
  std::vector<RatedComponentScore> scores;
  scores.reserve(ratings->size());
  for (const CachedRating& rating : *ratings) {
    scores.push_back({rating.type, rating.component, rating.concept_text,
                      ConceptScoreTable::RatingToScore(rating.rating)});
  }
  estimator->Build(scores);
  absl::MutexLock lock(&estimator_mutex_);
  estimator_ = std::move(estimator);
  estimator_built_at_writes_ = writes;
}

std::shared_ptr<const ScoreEstimator>
ConceptScoringService::CurrentEstimator() {
  bool stale = false;
  {
    absl::MutexLock lock(&estimator_mutex_);
    stale = cache_->writes() - estimator_built_at_writes_ >=
            options_.estimator_rebuild_every;
  }
  if (stale) RebuildEstimator();
  absl::MutexLock lock(&estimator_mutex_);
  return estimator_;
}

void ConceptScoringService::FillEstimates(
    const std::vector<int>& misses, const std::vector<ComponentType>& types,
    const std::vector<std::string>& components,
    const std::vector<std::string>& concepts, v1::ScoreResponse* response) {
  if (misses.empty()) return;
  const std::shared_ptr<const ScoreEstimator> estimator = CurrentEstimator();
  // A task asks about every concept of each of its few components.
  absl::flat_hash_map<std::pair<ComponentType, std::string>,
                      ScoreEstimator::Query>
      queries;
  for (int i : misses) {
    auto [it, inserted] = queries.try_emplace({types[i], components[i]});
    if (inserted) it->second = estimator->Prepare(types[i], components[i]);
    const ScoreEstimate estimate = estimator->Estimate(it->second, concepts[i]);
    v1::ScoreResult* result = response->mutable_results(i);
    result->set_score(estimate.score);
    result->set_source(v1::SCORE_SOURCE_ESTIMATED);
    result->set_raw_rating(0);
    result->set_scorer("estimator");
    result->set_uncertainty(estimate.uncertainty);
    result->set_spread(estimate.spread);
    for (const EstimateNeighbour& neighbour : estimate.neighbours) {
      v1::Neighbour* out = result->add_neighbours();
      out->set_component(neighbour.component);
      out->set_similarity(neighbour.similarity);
      out->set_score(neighbour.score);
    }
  }
  estimated_.fetch_add(static_cast<int64_t>(misses.size()),
                       std::memory_order_relaxed);
}

grpc::Status ConceptScoringService::Score(grpc::ServerContext* context,
                                          const v1::ScoreRequest* request,
                                          v1::ScoreResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kScore, ""));
    const absl::Time start = absl::Now();
    if (request->queries_size() == 0)
      return Invalid("queries: must not be empty");
    if (request->queries_size() > limits::kScoreQueries) {
      return Invalid(absl::StrCat("queries: at most ", limits::kScoreQueries,
                                  " per call, got ", request->queries_size()));
    }
    const int n = request->queries_size();
    std::vector<std::string> components(n), concepts(n);
    std::vector<ComponentType> types(n);
    for (int i = 0; i < n; ++i) {
      const v1::ScoreQuery& query = request->queries(i);
      absl::StatusOr<ComponentType> type =
          ComponentTypeFromProto(query.component_type());
      if (!type.ok()) {
        return Invalid(absl::StrCat("queries[", i,
                                    "].component_type: unknown value ",
                                    static_cast<int>(query.component_type())));
      }
      if (auto error = CheckText(
              query.component(),
              [i] { return absl::StrCat("queries[", i, "].component"); },
              limits::kTextBytes, components[i])) {
        return *error;
      }
      if (auto error = CheckText(
              query.concept_text(),
              [i] { return absl::StrCat("queries[", i, "].concept_text"); },
              limits::kTextBytes, concepts[i])) {
        return *error;
      }
      types[i] = *type;
    }

    std::vector<int> misses;
    for (int i = 0; i < n; ++i) {
      v1::ScoreResult* result = response->add_results();
      *result->mutable_query() = request->queries(i);
      std::optional<ScoreCache::Hit> cached =
          cache_->Find(types[i], components[i], concepts[i], hit_scorers_);
      if (cached.has_value()) {
        result->set_score(ConceptScoreTable::RatingToScore(cached->rating));
        result->set_source(v1::SCORE_SOURCE_CACHE);
        result->set_raw_rating(cached->rating);
        result->set_scorer(hit_scorers_[cached->scorer_index]);
      } else {
        misses.push_back(i);
      }
    }
    cache_hits_.fetch_add(n - static_cast<int64_t>(misses.size()),
                          std::memory_order_relaxed);
    queries_.fetch_add(n, std::memory_order_relaxed);

    if (!misses.empty() && llm_ != nullptr && !request->cache_only()) {
      // A caller that already gave up is owed no LLM calls.
      if (context->IsCancelled()) {
        return absl::CancelledError("the caller cancelled");
      }
      const auto wait =
          new_pair_quota_.TryTake(CallerOf(*context), misses.size());
      if (wait != TokenBucket::Clock::duration::zero()) {
        const int64_t retry_ms =
            std::chrono::duration_cast<std::chrono::milliseconds>(wait).count();
        context->AddTrailingMetadata("retry-after-ms",
                                     std::to_string(retry_ms));
        response->Clear();
        return absl::ResourceExhaustedError(
            absl::StrCat("queries: ", misses.size(),
                         " pairs are not in the cache, and this caller may "
                         "have at most ",
                         options_.new_pairs_per_minute_per_caller,
                         " rated a minute; retry in ", retry_ms, " ms"));
      }
      std::vector<PairToRate> pairs;
      pairs.reserve(misses.size());
      for (int i : misses)
        pairs.push_back({types[i], components[i], concepts[i]});
      const std::vector<absl::StatusOr<int>> ratings =
          llm_->RateAll(pairs, [context] { return context->IsCancelled(); });
      if (context->IsCancelled()) {
        return absl::CancelledError("the caller cancelled");
      }
      for (size_t k = 0; k < misses.size(); ++k) {
        v1::ScoreResult* result = response->mutable_results(misses[k]);
        if (ratings[k].ok()) {
          result->set_score(ConceptScoreTable::RatingToScore(*ratings[k]));
          result->set_source(v1::SCORE_SOURCE_LLM);
          result->set_raw_rating(*ratings[k]);
          result->set_scorer(llm_->scorer());
        } else {
          result->set_error(CallerFacingError(ratings[k].status()));
        }
      }
    } else {
      FillEstimates(misses, types, components, concepts, response);
    }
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
    if (request->texts_size() == 0) return Invalid("texts: must not be empty");
    if (request->texts_size() > limits::kScoreQueries) {
      return Invalid(absl::StrCat("texts: at most ", limits::kScoreQueries,
                                  " per call, got ", request->texts_size()));
    }
    for (int i = 0; i < request->texts_size(); ++i) {
      if (auto error = CheckText(
              request->texts(i), [i] { return absl::StrCat("texts[", i, "]"); },
              limits::kTextBytes)) {
        return *error;
      }
    }
    if (remote_embedder_ == nullptr) {
      // Cheaper to compute than to look up, so not cached.
      response->set_embedder(hashed_embedder_.name());
      response->set_dimension(hashed_embedder_.dimension());
      for (const std::string& text : request->texts()) {
        const std::vector<float> vector = hashed_embedder_.EmbedOne(text);
        response->add_embeddings()->mutable_values()->Add(vector.begin(),
                                                          vector.end());
      }
      return absl::OkStatus();
    }
    const std::string embedder = remote_embedder_->options().model;
    std::vector<std::string> normalized;
    std::vector<std::optional<std::vector<float>>> vectors;
    std::vector<std::string> missing;
    std::vector<int> missing_index;
    for (int i = 0; i < request->texts_size(); ++i) {
      normalized.push_back(NormalizeText(request->texts(i)));
      vectors.push_back(cache_->FindEmbedding(embedder, normalized.back()));
      if (!vectors.back().has_value()) {
        missing.push_back(normalized.back());
        missing_index.push_back(i);
      }
    }
    if (!missing.empty()) {
      absl::StatusOr<std::vector<std::vector<float>>> fetched =
          remote_embedder_->Embed(missing);
      if (!fetched.ok()) {
        return absl::Status(
            absl::StatusCode::kUnavailable,
            absl::StrCat("embedding endpoint: ", fetched.status().message()));
      }
      // Every vector, cached or new, must have one width: a model is built on
      // one embedder's vectors.
      const size_t width = (*fetched)[0].size();
      for (const auto& vector : vectors) {
        if (vector.has_value() && vector->size() != width) {
          return absl::Status(
              absl::StatusCode::kUnavailable,
              "embedding endpoint: vectors of a different width than "
              "the cached ones");
        }
      }
      for (size_t k = 0; k < missing.size(); ++k) {
        std::vector<float>& vector = (*fetched)[k];
        double norm = 0;
        for (float v : vector) norm += static_cast<double>(v) * v;
        norm = std::sqrt(norm);
        if (!(norm > 0) || !std::isfinite(norm)) {
          return absl::Status(
              absl::StatusCode::kUnavailable,
              "embedding endpoint: a zero or non-finite vector");
        }
        for (float& v : vector) v = static_cast<float>(v / norm);
        if (absl::Status stored =
                cache_->PutEmbedding(embedder, missing[k], vector);
            !stored.ok()) {
          Log(LogLevel::kWarning, "embedding_cache_write_failed",
              {{"error", std::string(stored.message())}});
        }
        vectors[missing_index[k]] = std::move(vector);
      }
    }
    response->set_embedder(embedder);
    response->set_dimension(static_cast<int>(vectors.front()->size()));
    for (const auto& vector : vectors) {
      response->add_embeddings()->mutable_values()->Add(vector->begin(),
                                                        vector->end());
    }
    return absl::OkStatus();
  }());
}

absl::StatusOr<ScoreCache::ImportCounts> ConceptScoringService::ImportRatings(
    const std::vector<CachedRating>& ratings) {
  absl::StatusOr<ScoreCache::ImportCounts> counts = cache_->Import(ratings);
  if (counts.ok() && counts->written > 0) RebuildEstimator();
  return counts;
}

grpc::Status ConceptScoringService::ImportScores(
    grpc::ServerContext* context, const v1::ImportScoresRequest* request,
    v1::ImportScoresResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    if (absl::Status s =
            AuthorizeCall(*context, auth::methods::kImportScores, "");
        !s.ok()) {
      return s;
    }
    std::string scorer;
    if (auto error = CheckText(
            request->scorer(), [] { return std::string("scorer"); },
            limits::kTextBytes, scorer)) {
      return *error;
    }
    if (!options_.allow_reserved_score_import &&
        (scorer == NormalizeText(kDatasetScorer) ||
         (llm_ != nullptr && scorer == NormalizeText(llm_->scorer())))) {
      return absl::Status(
          absl::StatusCode::kPermissionDenied,
          absl::StrCat("scorer: \"", request->scorer(),
                       "\" is written only by this service itself (start "
                       "it with --allow_reserved_score_import to import "
                       "under it)"));
    }
    if (request->records_size() == 0)
      return Invalid("records: must not be empty");
    if (request->records_size() > limits::kImportScoresRecords) {
      return Invalid(absl::StrCat("records: at most ",
                                  limits::kImportScoresRecords,
                                  " per call, got ", request->records_size()));
    }
    std::vector<CachedRating> ratings;
    ratings.reserve(request->records_size());
    for (int i = 0; i < request->records_size(); ++i) {
      const v1::ScoreRecord& record = request->records(i);
      const std::string field = absl::StrCat("records[", i, "]");
      absl::StatusOr<ComponentType> type =
          ComponentTypeFromProto(record.component_type());
      if (!type.ok()) return Invalid(field + ".component_type: unknown value");
      if (auto error = CheckText(
              record.component(), [&] { return field + ".component"; },
              limits::kTextBytes)) {
        return *error;
      }
      if (auto error = CheckText(
              record.concept_text(), [&] { return field + ".concept_text"; },
              limits::kTextBytes)) {
        return *error;
      }
      if (record.rating() < 1 || record.rating() > 10) {
        return Invalid(absl::StrCat(field, ".rating: must be 1-10, got ",
                                    record.rating()));
      }
      ratings.push_back(
          {*type, NormalizeText(record.component()),
           NormalizeText(record.concept_text()),
           NormalizeText(request->scorer()) == NormalizeText(kDatasetScorer)
               ? std::string(kDatasetScorer)
               : request->scorer(),
           record.rating()});
    }
    absl::StatusOr<ScoreCache::ImportCounts> counts = ImportRatings(ratings);
    if (!counts.ok()) return counts.status();
    response->set_written(counts->written);
    response->set_unchanged(counts->unchanged);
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
    const int64_t queries = queries_.load();
    const int64_t hits = cache_hits_.load();
    response->set_cache_entries(cache_->size());
    response->set_embedding_entries(cache_->embedding_count());
    response->set_queries(queries);
    response->set_cache_hits(hits);
    response->set_hit_rate(queries > 0 ? static_cast<double>(hits) / queries
                                       : 0);
    response->set_estimated(estimated_.load());
    if (llm_ != nullptr) {
      const OpenAiClientStats stats = llm_->client_stats();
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
