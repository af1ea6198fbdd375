// LlmScorer against a fake chat-completions endpoint: one prompt per
// distinct pair, ratings cached under the scorer's name, answers without a
// rating asked again and then reported, nothing asked after Shutdown.
#include "services/concept_scoring/llm_scorer.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/testing/fake_llm_server.h"
#include "gtest/gtest.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"

namespace taaco {
namespace {

using testing::FakeLlmServer;
using testing::FakeReply;

ConceptPair Pair(const std::string& item) {
  return {ComponentType::kObject, item, "can easily hurt someone"};
}

class LlmScorerTest : public ::testing::Test {
 protected:
  LlmScorerTest()
      : llm_([](const std::string&, const nlohmann::json& body) {
          const std::string prompt = body["messages"].back()["content"];
          return FakeReply::Chat(absl::StrContains(prompt, "knife") ? "9"
                                 : absl::StrContains(prompt, "garbage")
                                     ? "I would rather not say."
                                     : "2");
        }) {}
  void SetUp() override {
    ASSERT_TRUE(llm_.Start().ok());
    absl::StatusOr<std::unique_ptr<ScoreCache>> cache =
        ScoreCache::Open(TempDbPath(
            ::testing::UnitTest::GetInstance()->current_test_info()->name()));
    ASSERT_TRUE(cache.ok()) << cache.status();
    cache_ = *std::move(cache);
    scorer_ = std::make_unique<LlmScorer>(LlmOptions(llm_).llm,
                                          /*concurrency=*/4,
                                          /*parse_attempts=*/2, cache_.get());
  }

  std::vector<absl::StatusOr<int>> RateAll(
      const std::vector<ConceptPair>& pairs) {
    return scorer_->RateAll(pairs, [] { return false; });
  }

  FakeLlmServer llm_;
  std::unique_ptr<ScoreCache> cache_;
  std::unique_ptr<LlmScorer> scorer_;
};

TEST_F(LlmScorerTest, EachDistinctPairIsAskedOnceAndCachedUnderTheScorer) {
  const std::vector<absl::StatusOr<int>> ratings =
      RateAll({Pair("kitchen knife"), Pair("kitchen knife"), Pair("mug")});
  ASSERT_EQ(ratings.size(), 3u);
  EXPECT_EQ(ratings[0].value_or(0), 9);
  EXPECT_EQ(ratings[1].value_or(0), 9);
  EXPECT_EQ(ratings[2].value_or(0), 2);
  EXPECT_EQ(llm_.requests(), 2);
  EXPECT_EQ(scorer_->scorer(), "fake-model / rate-v1");
  std::optional<ScoreCache::Hit> cached =
      cache_->Find(ComponentType::kObject, "kitchen knife",
                   "can easily hurt someone", {scorer_->scorer()});
  ASSERT_TRUE(cached.has_value());
  EXPECT_EQ(cached->rating, 9);
  // Asked again, the cache answers.
  EXPECT_EQ(RateAll({Pair("kitchen knife")})[0].value_or(0), 9);
  EXPECT_EQ(llm_.requests(), 2);
}

TEST_F(LlmScorerTest, AnAnswerWithoutARatingIsAskedAgainThenReported) {
  const std::vector<absl::StatusOr<int>> ratings =
      RateAll({Pair("garbage bin")});
  EXPECT_FALSE(ratings[0].ok());
  EXPECT_EQ(llm_.requests(), 2);  // parse_attempts
  EXPECT_FALSE(cache_
                   ->Find(ComponentType::kObject, "garbage bin",
                          "can easily hurt someone", {scorer_->scorer()})
                   .has_value());
}

TEST_F(LlmScorerTest, ThePromptNamesTheTypeTheComponentAndTheConcept) {
  const std::string prompt = LlmScorer::Prompt(Pair("kitchen knife"));
  EXPECT_TRUE(absl::StrContains(prompt, "object \"kitchen knife\""));
  EXPECT_TRUE(absl::StrContains(prompt, "\"can easily hurt someone\""));
  EXPECT_TRUE(absl::StrContains(prompt, "1 to 10"));
}

TEST_F(LlmScorerTest, AfterShutdownNothingIsAsked) {
  scorer_->Shutdown();
  const std::vector<absl::StatusOr<int>> ratings = RateAll({Pair("mug")});
  EXPECT_EQ(ratings[0].status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(llm_.requests(), 0);
}

}  // namespace
}  // namespace taaco
