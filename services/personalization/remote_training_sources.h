#ifndef TAACO_SERVICES_PERSONALIZATION_REMOTE_TRAINING_SOURCES_H_
#define TAACO_SERVICES_PERSONALIZATION_REMOTE_TRAINING_SOURCES_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/time/time.h"
#include "services/personalization/score_fetcher.h"
#include "services/personalization/training_sources.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"

namespace taaco {

// A user's feedback from feedback-ingest, the single owner of feedback:
// their vocabulary, then every page of their feedback.
class RemoteFeedbackSource final : public FeedbackSource {
 public:
  explicit RemoteFeedbackSource(v1::FeedbackIngest::StubInterface* stub)
      : stub_(stub) {}
  absl::StatusOr<UserFeedback> Read(const std::string& user_id) override;
  absl::StatusOr<std::vector<std::string>> PriorContributors() override;

 private:
  v1::FeedbackIngest::StubInterface* stub_;
};

// Scores and embeddings from concept-scoring, which may wait on an LLM for
// up to `deadline` per call.
class RemoteScoreSource final : public ScoreSource {
 public:
  RemoteScoreSource(v1::ConceptScoring::StubInterface* stub,
                    absl::Duration deadline)
      : stub_(stub), fetcher_(stub, deadline) {}
  absl::StatusOr<ConceptScoreTable> Scores(
      const std::vector<ConceptPair>& pairs) override;
  absl::StatusOr<std::unique_ptr<TextEmbedder>> Embedder() override;

 private:
  v1::ConceptScoring::StubInterface* stub_;
  ScoreFetcher fetcher_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_REMOTE_TRAINING_SOURCES_H_
