#include "services/concept_scoring/llm_scorer.h"

#include "absl/strings/str_cat.h"
#include "common/util/printable_excerpt.h"
#include "common/util/structured_log.h"
#include "services/concept_scoring/rating_parser.h"

namespace taaco {

LlmScorer::LlmScorer(OpenAiClientOptions options, int concurrency,
                     int parse_attempts, ScoreCache* cache)
    : client_(std::move(options)),
      scorer_(absl::StrCat(client_.options().model, " / ", kPromptVersion)),
      parse_attempts_(std::max(1, parse_attempts)),
      cache_(cache),
      workers_(std::max(1, concurrency)) {}

std::string LlmScorer::Prompt(const ConceptPair& pair) {
  return absl::StrCat(
      "On a scale from 1 to 10, how well does the following description apply "
      "to the ",
      ComponentTypeName(pair.type), " \"", pair.item, "\"? Description: \"",
      pair.concept_text,
      "\". 1 means it does not apply at all, 10 means it applies perfectly. "
      "Answer with the number only.");
}

std::string LlmScorer::Key(const ConceptPair& pair) {
  return absl::StrCat(static_cast<int>(pair.type), "\x1f", pair.item, "\x1f",
                      pair.concept_text);
}

absl::StatusOr<int> LlmScorer::AskOnce(const ConceptPair& pair) {
  absl::Status last;
  for (int attempt = 0; attempt < parse_attempts_; ++attempt) {
    absl::StatusOr<std::string> answer = client_.Complete(Prompt(pair));
    if (!answer.ok()) return answer.status();  // the client already retried
    if (std::optional<int> rating = ParseRating(*answer); rating.has_value()) {
      return *rating;
    }
    last = absl::DataLossError(absl::StrCat(
        "unparseable LLM answer: \"", PrintableExcerpt(*answer, 120), "\""));
  }
  return absl::Status(last.code(), absl::StrCat(last.message(), " (after ",
                                                parse_attempts_, " attempts)"));
}

void LlmScorer::Resolve(const std::string& key, ConceptPair pair,
                        std::shared_ptr<Flight> flight) {
  {
    // Nobody waits any more (every caller gave up), or the service stops:
    // no LLM request for it.
    absl::MutexLock lock(&flights_mutex_);
    if (flight->waiters == 0 || stopping_.load()) {
      flight->result =
          stopping_.load()
              ? absl::UnavailableError("concept-scoring is shutting down")
              : absl::CancelledError("every caller gave up");
      flights_.erase(key);
      flight->done.Notify();
      return;
    }
  }
  absl::StatusOr<int> rating = AskOnce(pair);
  if (rating.ok()) {
    CachedRating row{pair.type, pair.item, pair.concept_text, scorer_, *rating};
    absl::StatusOr<int> stored = cache_->Put(row);
    if (stored.ok()) {
      // Another replica may have rated the pair first: serve what every
      // replica serves.
      rating = *stored;
    } else {
      // The answer is still good for this request; it just is not cached.
      Log(LogLevel::kWarning, "cache_write_failed",
          {{"error", std::string(stored.status().message())}});
    }
  }
  absl::MutexLock lock(&flights_mutex_);
  flight->result = rating;
  // Erased only after the cache holds the answer, so that a request
  // arriving now finds either the flight or the cache entry.
  flights_.erase(key);
  flight->done.Notify();
}

std::vector<absl::StatusOr<int>> LlmScorer::RateAll(
    const std::vector<ConceptPair>& pairs,
    absl::FunctionRef<bool()> cancelled) {
  std::vector<std::shared_ptr<Flight>> waits(pairs.size());
  std::vector<absl::StatusOr<int>> results(pairs.size(),
                                           absl::UnknownError("pending"));
  if (stopping_.load()) {
    results.assign(pairs.size(),
                   absl::UnavailableError("concept-scoring is shutting down"));
    return results;
  }
  {
    absl::MutexLock lock(&flights_mutex_);
    for (size_t i = 0; i < pairs.size(); ++i) {
      const std::string key = Key(pairs[i]);
      auto it = flights_.find(key);
      if (it != flights_.end()) {
        waits[i] = it->second;
        ++waits[i]->waiters;
        continue;
      }
      if (std::optional<ScoreCache::Hit> cached = cache_->Find(
              pairs[i].type, pairs[i].item, pairs[i].concept_text, {scorer_});
          cached.has_value()) {
        results[i] = cached->rating;
        continue;
      }
      auto flight = std::make_shared<Flight>();
      flight->waiters = 1;
      flights_.emplace(key, flight);
      waits[i] = flight;
      workers_.Schedule([this, key, pair = pairs[i], flight]() mutable {
        Resolve(key, std::move(pair), std::move(flight));
      });
    }
  }
  bool gave_up = false;
  for (size_t i = 0; i < pairs.size(); ++i) {
    if (waits[i] == nullptr) continue;
    while (!gave_up && !waits[i]->done.WaitForNotificationWithTimeout(
                           absl::Milliseconds(50))) {
      gave_up = cancelled();
    }
    if (waits[i]->done.HasBeenNotified()) {
      absl::MutexLock lock(&flights_mutex_);
      results[i] = waits[i]->result;
      --waits[i]->waiters;
      continue;
    }
    absl::MutexLock lock(&flights_mutex_);
    --waits[i]->waiters;
    results[i] = absl::CancelledError("the caller gave up");
  }
  return results;
}

void LlmScorer::Shutdown() {
  stopping_.store(true);
  client_.Stop();
}

}  // namespace taaco
