#include "tests/services/personalization/fake_training_sources.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "tests/core/synthetic_user.h"

namespace taaco::testing {

FakeTrainingSources::FakeTrainingSources(ConceptScoreTable scores)
    : scores_(std::move(scores)) {}

void FakeTrainingSources::SetUser(const std::string& user_id,
                                  UserFeedback feedback, bool consents) {
  absl::MutexLock lock(&mutex_);
  users_[user_id] = {std::move(feedback), consents};
}

void FakeTrainingSources::SetConsent(const std::string& user_id,
                                     bool consents) {
  absl::MutexLock lock(&mutex_);
  users_[user_id].consents = consents;
}

absl::StatusOr<UserFeedback> FakeTrainingSources::Read(
    const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  auto found = users_.find(user_id);
  if (found == users_.end()) return UserFeedback{};
  return found->second.feedback;
}

absl::StatusOr<std::vector<std::string>>
FakeTrainingSources::PriorContributors() {
  absl::MutexLock lock(&mutex_);
  std::vector<std::string> contributors;
  for (const auto& [user_id, user] : users_) {
    if (user.consents) contributors.push_back(user_id);
  }
  return contributors;
}

absl::StatusOr<ConceptScoreTable> FakeTrainingSources::Scores(
    const std::vector<ConceptPair>& pairs) {
  ConceptScoreTable table;
  for (const ConceptPair& pair : pairs) {
    table.Set(
        pair.type, pair.item, pair.concept_text,
        scores_.Find(pair.type, pair.item, pair.concept_text).value_or(0.5));
  }
  return table;
}

absl::StatusOr<std::unique_ptr<TextEmbedder>> FakeTrainingSources::Embedder() {
  return std::make_unique<HashedNgramEmbedder>();
}

UserFeedback SyntheticFeedback(const std::string& user_id, bool flipped) {
  const SyntheticUser synthetic = MakeSyntheticUser();
  UserFeedback feedback;
  feedback.vocabulary = synthetic.vocabulary;
  feedback.tasks = synthetic.feedback;
  for (size_t i = 0; i < feedback.tasks.size(); ++i) {
    if (flipped) {
      for (PreferenceLevel& level : feedback.tasks[i].levels) {
        level.adaptation = level.adaptation == Adaptation::kRemind
                               ? Adaptation::kDoNow
                               : Adaptation::kRemind;
      }
    }
    feedback.feedback_ids.push_back(absl::StrCat(user_id, "-", i));
    feedback.corrects_decision.push_back(false);
  }
  return feedback;
}

}  // namespace taaco::testing
