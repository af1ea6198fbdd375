#include "services/concept_scoring/pair_scorer.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/time/time.h"
#include "common/testing/fake_llm_server.h"
#include "gtest/gtest.h"
#include "services/concept_scoring/score_cache.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"

namespace taaco {
namespace {

using testing::FakeLlmServer;
using testing::FakeReply;
using Results = google::protobuf::RepeatedPtrField<v1::ScoreResult>;

constexpr char kCurated[] = "curated";

// A cache file holding curated ratings of two objects.
std::unique_ptr<ScoreCache> CuratedCache(const std::string& name) {
  absl::StatusOr<std::unique_ptr<ScoreCache>> cache =
      ScoreCache::Open(TempDbPath(name));
  EXPECT_TRUE(cache.ok()) << cache.status();
  EXPECT_TRUE((*cache)
                  ->Import({{ComponentType::kObject, "kitchen knife",
                             "can easily hurt someone", kCurated, 10},
                            {ComponentType::kObject, "coffee mug",
                             "can easily hurt someone", kCurated, 2}})
                  .ok());
  return *std::move(cache);
}

ConceptPair Object(const std::string& item) {
  return {ComponentType::kObject, item, "can easily hurt someone"};
}

Results EmptyResults(size_t n) {
  Results results;
  for (size_t i = 0; i < n; ++i) results.Add();
  return results;
}

ConceptScoringOptions Offline() {
  ConceptScoringOptions options;
  options.trusted_scorers = {kCurated};
  return options;
}

TEST(PairScorerTest, OfflineHitsNameTheirScorerAndMissesAreEstimated) {
  std::unique_ptr<ScoreCache> cache = CuratedCache("offline");
  PairScorer scorer(Offline(), cache.get());
  const std::vector<ConceptPair> pairs = {Object("kitchen knife"),
                                          Object("bread knife")};
  Results results = EmptyResults(pairs.size());
  absl::Duration retry_after;
  ASSERT_TRUE(scorer.Score(pairs, {"robot"}, results, retry_after).ok());
  EXPECT_EQ(results[0].source(), v1::SCORE_SOURCE_CACHE);
  EXPECT_EQ(results[0].scorer(), kCurated);
  EXPECT_EQ(results[0].raw_rating(), 10);
  EXPECT_EQ(results[1].source(), v1::SCORE_SOURCE_ESTIMATED);
  EXPECT_EQ(results[1].scorer(), "estimator");
  ASSERT_GT(results[1].neighbours_size(), 0);
  // The nearest rated object shares the word "knife".
  EXPECT_EQ(results[1].neighbours(0).component(), "kitchen knife");
  EXPECT_EQ(scorer.active_scorer(), "estimator");
  const PairScorer::Counts counts = scorer.counts();
  EXPECT_EQ(counts.queries, 2);
  EXPECT_EQ(counts.cache_hits, 1);
  EXPECT_EQ(counts.estimated, 1);
}

class PairScorerWithLlmTest : public ::testing::Test {
 protected:
  PairScorerWithLlmTest()
      : llm_([](const std::string&, const nlohmann::json&) {
          return FakeReply::Chat("7");
        }) {}
  void SetUp() override { ASSERT_TRUE(llm_.Start().ok()); }

  ConceptScoringOptions Options() {
    ConceptScoringOptions options = LlmOptions(llm_);
    options.trusted_scorers = {kCurated};
    return options;
  }

  FakeLlmServer llm_;
};

TEST_F(PairScorerWithLlmTest, MissesAreAskedOnceAndThenServedFromTheCache) {
  std::unique_ptr<ScoreCache> cache = CuratedCache("llm");
  PairScorer scorer(Options(), cache.get());
  const std::vector<ConceptPair> pairs = {Object("coffee mug"),
                                          Object("paper towel")};
  for (int round = 0; round < 2; ++round) {
    Results results = EmptyResults(pairs.size());
    absl::Duration retry_after;
    ASSERT_TRUE(scorer.Score(pairs, {"robot"}, results, retry_after).ok());
    EXPECT_EQ(results[0].source(), v1::SCORE_SOURCE_CACHE);
    EXPECT_EQ(results[1].source(),
              round == 0 ? v1::SCORE_SOURCE_LLM : v1::SCORE_SOURCE_CACHE);
    EXPECT_EQ(results[1].raw_rating(), 7);
    EXPECT_EQ(results[1].scorer(), scorer.active_scorer());
  }
  EXPECT_EQ(llm_.requests(), 1);
}

TEST_F(PairScorerWithLlmTest, CacheOnlyCallsAreEstimatedAndAskNothing) {
  std::unique_ptr<ScoreCache> cache = CuratedCache("cache_only");
  PairScorer scorer(Options(), cache.get());
  Results results = EmptyResults(1);
  absl::Duration retry_after;
  ASSERT_TRUE(scorer
                  .Score({Object("bread knife")},
                         {"robot", /*cache_only=*/true}, results, retry_after)
                  .ok());
  EXPECT_EQ(results[0].source(), v1::SCORE_SOURCE_ESTIMATED);
  EXPECT_EQ(llm_.requests(), 0);
}

TEST_F(PairScorerWithLlmTest, ACallerBeyondItsQuotaWaitsAndOthersDoNot) {
  std::unique_ptr<ScoreCache> cache = CuratedCache("quota");
  ConceptScoringOptions options = Options();
  options.new_pairs_per_minute_per_caller = 2;
  PairScorer scorer(options, cache.get());
  // A call larger than the burst is granted once and leaves the caller in
  // debt; its next new pair waits.
  const std::vector<ConceptPair> three = {Object("a"), Object("b"),
                                          Object("c")};
  Results results = EmptyResults(three.size());
  absl::Duration retry_after;
  ASSERT_TRUE(scorer.Score(three, {"greedy robot"}, results, retry_after).ok());
  EXPECT_EQ(llm_.requests(), 3);
  Results more = EmptyResults(1);
  const absl::Status refused =
      scorer.Score({Object("d")}, {"greedy robot"}, more, retry_after);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted) << refused;
  EXPECT_GT(retry_after, absl::Seconds(1));
  EXPECT_EQ(llm_.requests(), 3);
  // Hits cost no quota; another caller has a quota of its own.
  Results hit = EmptyResults(1);
  EXPECT_TRUE(
      scorer.Score({Object("coffee mug")}, {"greedy robot"}, hit, retry_after)
          .ok());
  Results other = EmptyResults(1);
  EXPECT_TRUE(
      scorer.Score({Object("d")}, {"other robot"}, other, retry_after).ok());
  EXPECT_EQ(other[0].source(), v1::SCORE_SOURCE_LLM);
  EXPECT_EQ(llm_.requests(), 4);
}

TEST_F(PairScorerWithLlmTest, ACallerThatGaveUpIsOwedNoLlmCalls) {
  std::unique_ptr<ScoreCache> cache = CuratedCache("cancelled");
  PairScorer scorer(Options(), cache.get());
  Results results = EmptyResults(1);
  absl::Duration retry_after;
  const absl::Status status =
      scorer.Score({Object("paper towel")},
                   {"robot", false, [] { return true; }}, results, retry_after);
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled) << status;
  EXPECT_EQ(llm_.requests(), 0);
}

TEST_F(PairScorerWithLlmTest, AFailedRatingIsThatPairsErrorNotTheCalls) {
  llm_.set_responder([](const std::string&, const nlohmann::json&) {
    return FakeReply::Status(500, "upstream is down");
  });
  std::unique_ptr<ScoreCache> cache = CuratedCache("failed");
  PairScorer scorer(Options(), cache.get());
  Results results = EmptyResults(2);
  absl::Duration retry_after;
  ASSERT_TRUE(scorer
                  .Score({Object("coffee mug"), Object("paper towel")},
                         {"robot"}, results, retry_after)
                  .ok());
  EXPECT_EQ(results[0].source(), v1::SCORE_SOURCE_CACHE);
  EXPECT_FALSE(results[1].error().empty());
  EXPECT_EQ(results[1].score(), 0);
}

}  // namespace
}  // namespace taaco
