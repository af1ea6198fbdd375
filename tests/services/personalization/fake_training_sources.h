#ifndef TAACO_TESTS_SERVICES_PERSONALIZATION_FAKE_TRAINING_SOURCES_H_
#define TAACO_TESTS_SERVICES_PERSONALIZATION_FAKE_TRAINING_SOURCES_H_

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "services/personalization/training_sources.h"

namespace taaco::testing {

// feedback-ingest and concept-scoring as a training reads them, held in
// memory: users' feedback and consent as the test sets them, scores from
// one table (0.5 for pairs it lacks), the hashed n-gram embedder.
// Thread-safe.
class FakeTrainingSources final : public FeedbackSource, public ScoreSource {
 public:
  explicit FakeTrainingSources(ConceptScoreTable scores);

  void SetUser(const std::string& user_id, UserFeedback feedback,
               bool consents);
  void SetConsent(const std::string& user_id, bool consents);

  // A user never set has no feedback.
  absl::StatusOr<UserFeedback> Read(const std::string& user_id) override;
  absl::StatusOr<std::vector<std::string>> PriorContributors() override;
  absl::StatusOr<ConceptScoreTable> Scores(
      const std::vector<ConceptPair>& pairs) override;
  absl::StatusOr<std::unique_ptr<TextEmbedder>> Embedder() override;

 private:
  struct User {
    UserFeedback feedback;
    bool consents = false;
  };
  const ConceptScoreTable scores_;
  absl::Mutex mutex_;
  std::map<std::string, User> users_ ABSL_GUARDED_BY(mutex_);  // by id
};

// The synthetic user's feedback (tests/core/synthetic_user.h) under
// feedback ids of `user_id`'s own; `flipped`: the opposite person (fragile
// objects done now, the rest only reminded, and nothing waits for sleep).
UserFeedback SyntheticFeedback(const std::string& user_id,
                               bool flipped = false);

}  // namespace taaco::testing

#endif  // TAACO_TESTS_SERVICES_PERSONALIZATION_FAKE_TRAINING_SOURCES_H_
