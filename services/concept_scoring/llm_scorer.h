#ifndef TAACO_SERVICES_CONCEPT_SCORING_LLM_SCORER_H_
#define TAACO_SERVICES_CONCEPT_SCORING_LLM_SCORER_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/core/domain/task_types.h"
#include "common/llm/openai_client.h"
#include "common/util/worker_pool.h"
#include "services/concept_scoring/score_cache.h"

namespace taaco {

// The commonsense step's LLM side: one independent prompt per pair, answers
// parsed into a 1-10 rating (unparseable answers are asked again, then
// reported), successful ratings written to the cache under `scorer()`.
// Misses run on `concurrency` worker threads; concurrent requests for the
// same pair share one LLM call (single-flight). A pair whose every caller
// has given up by the time a worker reaches it is not asked at all.
class LlmScorer {
 public:
  // Bump when the prompt changes: the scorer name carries it, so answers to
  // an old prompt are never served as answers to the new one.
  static constexpr char kPromptVersion[] = "rate-v1";

  LlmScorer(OpenAiClientOptions options, int concurrency, int parse_attempts,
            ScoreCache* cache);

  // "<model> / rate-v1".
  const std::string& scorer() const { return scorer_; }

  // The prompt for one pair.
  static std::string Prompt(const ConceptPair& pair);

  // Rates every pair (normalized texts; in parallel, deduplicated against
  // in-flight calls and the cache); one result per pair, in order. `cancelled`
  // is polled while waiting: once it says true, the call stops waiting and its
  // unanswered pairs are CANCELLED (and asked of nobody, if no one else wants
  // them).
  std::vector<absl::StatusOr<int>> RateAll(
      const std::vector<ConceptPair>& pairs,
      absl::FunctionRef<bool()> cancelled);

  // From now on no LLM request starts: queued pairs and waiting calls end
  // with UNAVAILABLE, requests in progress are abandoned (at SIGTERM).
  void Shutdown();

  OpenAiClientStats client_stats() const { return client_.stats(); }

 private:
  struct Flight {
    absl::Notification done;
    absl::StatusOr<int> result = absl::UnknownError("pending");
    // Calls still waiting for it; changed under flights_mutex_.
    int waiters = 0;
  };
  static std::string Key(const ConceptPair& pair);
  absl::StatusOr<int> AskOnce(const ConceptPair& pair);
  void Resolve(const std::string& key, ConceptPair pair,
               std::shared_ptr<Flight> flight);

  OpenAiClient client_;
  std::string scorer_;
  int parse_attempts_;
  ScoreCache* cache_;
  absl::Mutex flights_mutex_;
  absl::flat_hash_map<std::string, std::shared_ptr<Flight>> flights_
      ABSL_GUARDED_BY(flights_mutex_);
  std::atomic<bool> stopping_{false};
  // Last member: its destructor drains the queue while the rest still lives.
  WorkerPool workers_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_LLM_SCORER_H_
