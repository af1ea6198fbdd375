#ifndef TAACO_SERVICES_PERSONALIZATION_REMOTE_EMBEDDER_H_
#define TAACO_SERVICES_PERSONALIZATION_REMOTE_EMBEDDER_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/core/text/text_embedder.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {

// Language embeddings served by concept-scoring (the core library's
// pluggable embedder, remote form): whatever embedder that service runs is
// the one models are trained with.
class RemoteEmbedder : public TextEmbedder {
 public:
  // Asks once for the embedder's name and width.
  static absl::StatusOr<std::unique_ptr<RemoteEmbedder>> Connect(
      v1::ConceptScoring::StubInterface* stub, absl::Duration deadline);

  int dimension() const override { return dimension_; }
  std::string name() const override { return name_; }
  absl::StatusOr<std::vector<std::vector<float>>> Embed(
      const std::vector<std::string>& texts) const override;

 private:
  RemoteEmbedder(v1::ConceptScoring::StubInterface* stub,
                 absl::Duration deadline)
      : stub_(stub), deadline_(deadline) {}
  absl::StatusOr<v1::EmbedResponse> Call(
      const std::vector<std::string>& texts) const;

  v1::ConceptScoring::StubInterface* stub_;
  absl::Duration deadline_;
  std::string name_;
  int dimension_ = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_REMOTE_EMBEDDER_H_
