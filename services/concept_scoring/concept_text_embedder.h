#ifndef TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_TEXT_EMBEDDER_H_
#define TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_TEXT_EMBEDDER_H_

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/llm/openai_client.h"
#include "google/protobuf/repeated_ptr_field.h"
#include "services/concept_scoring/score_cache.h"
#include "taaco/v1/concept_scoring.pb.h"

namespace taaco {

// What Embed does once a request is authorized and validated. Offline, the
// embedded hashed n-gram embedder (cheaper to compute than to look up, so
// not cached). With an endpoint, its vectors, cached by (model, normalized
// text) and scaled to unit length; every vector of one answer, cached or
// new, has one width, since a model is built on one embedder's vectors.
// Thread-safe.
class ConceptTextEmbedder {
 public:
  // `remote.base_url` empty: offline. `cache` outlives this.
  ConceptTextEmbedder(const OpenAiClientOptions& remote, ScoreCache* cache);

  // Sets the embedder's name, the dimension and one vector per text, in
  // order. UNAVAILABLE when the endpoint fails or answers vectors that
  // cannot be used (zero, non-finite, or of another width than the
  // cached ones).
  absl::Status Embed(
      const google::protobuf::RepeatedPtrField<std::string>& texts,
      v1::EmbedResponse& response);

 private:
  ScoreCache* const cache_;
  HashedNgramEmbedder hashed_;
  std::unique_ptr<OpenAiClient> remote_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_TEXT_EMBEDDER_H_
