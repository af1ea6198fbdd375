#ifndef TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_

#include "common/core/hashed_ngram_embedder.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {

// The concept-scoring service. Embed answers with the embedded default
// embedder; the scoring cache is not built yet, so Score, ImportScores and
// GetStats answer UNIMPLEMENTED (the generated default).
class ConceptScoringService final : public v1::ConceptScoring::Service {
 public:
  // Texts per Embed call and bytes per text.
  static constexpr int kMaxBatch = 1024;
  static constexpr size_t kMaxTextBytes = 4096;

  grpc::Status Embed(grpc::ServerContext* context,
                     const v1::EmbedRequest* request,
                     v1::EmbedResponse* response) override;

 private:
  HashedNgramEmbedder embedder_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_SERVICE_H_
