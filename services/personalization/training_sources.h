#ifndef TAACO_SERVICES_PERSONALIZATION_TRAINING_SOURCES_H_
#define TAACO_SERVICES_PERSONALIZATION_TRAINING_SOURCES_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

// A user's feedback and vocabulary, as a training reads them.
struct UserFeedback {
  Vocabulary vocabulary;
  std::vector<TaskFeedback> tasks;        // in the order they were given
  std::vector<std::string> feedback_ids;  // one per task
  // Per task: whether it corrects a recorded decision (CorrectDecision).
  std::vector<bool> corrects_decision;
};

// Where a training reads a user's feedback (feedback-ingest in the service).
class FeedbackSource {
 public:
  virtual ~FeedbackSource() = default;
  // UNAVAILABLE when the source cannot be reached (the training is retried).
  virtual absl::StatusOr<UserFeedback> Read(const std::string& user_id) = 0;
  // The users who consent to their feedback training the population prior,
  // in user id order.
  virtual absl::StatusOr<std::vector<std::string>> PriorContributors() = 0;
};

// Where a training reads concept scores and text embeddings
// (concept-scoring in the service).
class ScoreSource {
 public:
  virtual ~ScoreSource() = default;
  // A score for every pair (estimated where no rating can be had).
  virtual absl::StatusOr<ConceptScoreTable> Scores(
      const std::vector<ConceptPair>& pairs) = 0;
  // The embedder concept texts are embedded with, for one training.
  virtual absl::StatusOr<std::unique_ptr<TextEmbedder>> Embedder() = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_TRAINING_SOURCES_H_
