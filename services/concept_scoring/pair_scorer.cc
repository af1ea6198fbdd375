#include "services/concept_scoring/pair_scorer.h"

#include <chrono>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/core/domain/concept_score_table.h"
#include "common/util/printable_excerpt.h"
#include "common/util/structured_log.h"

namespace taaco {
namespace {

constexpr size_t kCallerErrorBytes = 96;

// What a caller learns of a failed rating: the status and the start of
// its message, printable, never the upstream reply at length (it may echo
// the prompt, or anything the endpoint chose to say).
std::string CallerFacingError(const absl::Status& status) {
  return absl::StrCat(absl::StatusCodeToString(status.code()), ": ",
                      PrintableExcerpt(status.message(), kCallerErrorBytes));
}

}  // namespace

PairScorer::PairScorer(const ConceptScoringOptions& options, ScoreCache* cache)
    : estimator_rebuild_every_(options.estimator_rebuild_every),
      estimator_max_ratings_(options.estimator_max_ratings),
      new_pairs_per_minute_per_caller_(options.new_pairs_per_minute_per_caller),
      cache_(cache),
      new_pair_quota_(options.new_pairs_per_minute_per_caller / 60.0,
                      options.new_pairs_per_minute_per_caller,
                      /*max_keys=*/65536) {
  if (!options.llm.base_url.empty()) {
    llm_ = std::make_unique<LlmScorer>(options.llm, options.llm_concurrency,
                                       options.llm_parse_attempts, cache_);
    hit_scorers_.push_back(llm_->scorer());
  }
  for (const std::string& scorer : options.trusted_scorers) {
    if (llm_ == nullptr || scorer != llm_->scorer())
      hit_scorers_.push_back(scorer);
  }
  RebuildEstimator();
}

std::string PairScorer::active_scorer() const {
  return llm_ != nullptr ? llm_->scorer() : "estimator";
}

PairScorer::Counts PairScorer::counts() const {
  return {queries_.load(), cache_hits_.load(), estimated_.load()};
}

void PairScorer::Shutdown() {
  if (llm_ != nullptr) llm_->Shutdown();
}

void PairScorer::RebuildEstimator() {
  auto estimator = std::make_shared<ScoreEstimator>();
  const int64_t writes = cache_->writes();
  absl::StatusOr<std::vector<CachedRating>> ratings =
      cache_->Snapshot(hit_scorers_, estimator_max_ratings_);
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

std::shared_ptr<const ScoreEstimator> PairScorer::CurrentEstimator() {
  bool stale = false;
  {
    absl::MutexLock lock(&estimator_mutex_);
    stale = cache_->writes() - estimator_built_at_writes_ >=
            estimator_rebuild_every_;
  }
  if (stale) RebuildEstimator();
  absl::MutexLock lock(&estimator_mutex_);
  return estimator_;
}

absl::Status PairScorer::Score(
    const std::vector<ConceptPair>& pairs, const Call& call,
    google::protobuf::RepeatedPtrField<v1::ScoreResult>& results,
    absl::Duration& retry_after) {
  const int n = static_cast<int>(pairs.size());
  std::vector<int> misses;
  for (int i = 0; i < n; ++i) {
    const ConceptPair& pair = pairs[i];
    std::optional<ScoreCache::Hit> cached =
        cache_->Find(pair.type, pair.item, pair.concept_text, hit_scorers_);
    if (!cached.has_value()) {
      misses.push_back(i);
      continue;
    }
    v1::ScoreResult& result = results[i];
    result.set_score(ConceptScoreTable::RatingToScore(cached->rating));
    result.set_source(v1::SCORE_SOURCE_CACHE);
    result.set_raw_rating(cached->rating);
    result.set_scorer(hit_scorers_[cached->scorer_index]);
  }
  cache_hits_.fetch_add(n - static_cast<int64_t>(misses.size()),
                        std::memory_order_relaxed);
  queries_.fetch_add(n, std::memory_order_relaxed);
  if (misses.empty()) return absl::OkStatus();
  if (llm_ != nullptr && !call.cache_only) {
    return AskLlm(misses, pairs, call, results, retry_after);
  }
  FillEstimates(misses, pairs, results);
  return absl::OkStatus();
}

absl::Status PairScorer::AskLlm(
    const std::vector<int>& misses, const std::vector<ConceptPair>& pairs,
    const Call& call,
    google::protobuf::RepeatedPtrField<v1::ScoreResult>& results,
    absl::Duration& retry_after) {
  // A caller that already gave up is owed no LLM calls.
  if (call.cancelled()) return absl::CancelledError("the caller cancelled");
  const auto wait = new_pair_quota_.TryTake(call.caller, misses.size());
  if (wait != TokenBucket::Clock::duration::zero()) {
    retry_after = absl::FromChrono(
        std::chrono::duration_cast<std::chrono::milliseconds>(wait));
    return absl::ResourceExhaustedError(absl::StrCat(
        "queries: ", misses.size(),
        " pairs are not in the cache, and this caller may have at most ",
        new_pairs_per_minute_per_caller_, " rated a minute; retry in ",
        absl::ToInt64Milliseconds(retry_after), " ms"));
  }
  std::vector<ConceptPair> to_rate;
  to_rate.reserve(misses.size());
  for (int i : misses) to_rate.push_back(pairs[i]);
  const std::vector<absl::StatusOr<int>> ratings =
      llm_->RateAll(to_rate, call.cancelled);
  if (call.cancelled()) return absl::CancelledError("the caller cancelled");
  for (size_t k = 0; k < misses.size(); ++k) {
    v1::ScoreResult& result = results[misses[k]];
    if (ratings[k].ok()) {
      result.set_score(ConceptScoreTable::RatingToScore(*ratings[k]));
      result.set_source(v1::SCORE_SOURCE_LLM);
      result.set_raw_rating(*ratings[k]);
      result.set_scorer(llm_->scorer());
    } else {
      result.set_error(CallerFacingError(ratings[k].status()));
    }
  }
  return absl::OkStatus();
}

void PairScorer::FillEstimates(
    const std::vector<int>& misses, const std::vector<ConceptPair>& pairs,
    google::protobuf::RepeatedPtrField<v1::ScoreResult>& results) {
  const std::shared_ptr<const ScoreEstimator> estimator = CurrentEstimator();
  // A task asks about every concept of each of its few components.
  absl::flat_hash_map<std::pair<ComponentType, std::string>,
                      ScoreEstimator::Query>
      queries;
  for (int i : misses) {
    const ConceptPair& pair = pairs[i];
    auto [it, inserted] = queries.try_emplace({pair.type, pair.item});
    if (inserted) it->second = estimator->Prepare(pair.type, pair.item);
    const ScoreEstimate estimate =
        estimator->Estimate(it->second, pair.concept_text);
    v1::ScoreResult& result = results[i];
    result.set_score(estimate.score);
    result.set_source(v1::SCORE_SOURCE_ESTIMATED);
    result.set_raw_rating(0);
    result.set_scorer("estimator");
    result.set_uncertainty(estimate.uncertainty);
    result.set_spread(estimate.spread);
    for (const EstimateNeighbour& neighbour : estimate.neighbours) {
      v1::Neighbour* out = result.add_neighbours();
      out->set_component(neighbour.component);
      out->set_similarity(neighbour.similarity);
      out->set_score(neighbour.score);
    }
  }
  estimated_.fetch_add(static_cast<int64_t>(misses.size()),
                       std::memory_order_relaxed);
}

}  // namespace taaco
