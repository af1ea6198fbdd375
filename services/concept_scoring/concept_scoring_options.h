#ifndef TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_OPTIONS_H_
#define TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "common/llm/openai_client.h"

namespace taaco {

// How concept-scoring answers: its LLM and embedding endpoints, which
// cached scorers it trusts, the estimator's index and the callers' quota.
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

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_OPTIONS_H_
