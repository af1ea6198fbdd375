// concept-scoring against an LLM endpoint that misbehaves: every reply
// shape, oversized bodies, non-finite numbers; spend bounded by a rate, a
// per-caller quota and callers that give up; reserved scorer names.
#include <atomic>
#include <chrono>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/limits.h"
#include "common/llm/openai_client.h"
#include "common/testing/fake_llm_server.h"
#include "gtest/gtest.h"
#include "services/concept_scoring/rating_parser.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::FakeLlmServer;
using ::taaco::testing::FakeReply;

v1::ScoreRequest Misses(int count, const std::string& prefix = "gadget") {
  v1::ScoreRequest request;
  for (int i = 0; i < count; ++i) {
    v1::ScoreQuery* query = request.add_queries();
    query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    query->set_component(absl::StrCat(prefix, " ", i));
    query->set_concept_text("is fragile");
  }
  return request;
}

FakeReply Raw(const std::string& body) {
  FakeReply reply;
  reply.body = body;
  return reply;
}

// Today's and yesterday's malformed answers: each fails its own query
// (or is retried), none ends the process, and the service keeps answering.
TEST(LlmHardeningTest, MalformedChatRepliesFailTheirQueryOnly) {
  const std::vector<std::string> bodies = {
      R"({"choices":[null]})",
      R"({"choices":["x"]})",
      R"({"choices":[{"message":"text"}]})",
      R"({"choices":[{"message":{"content":5}}]})",
      R"({"choices":[{"message":{"content":1e400}}]})",
      R"({"choices":{}})",
      R"([1, 2, 3])",
      R"({"choices":[{"message":{"content":"7)",                   // cut off
      "{\"choices\":[{\"message\":{\"content\":\"\xe2\x82\"}}]}",  // cut UTF-8
      "null",
      "",
  };
  std::atomic<size_t> next{0};
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    return Raw(bodies[next.fetch_add(1) % bodies.size()]);
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.llm.max_attempts = 1;
  options.llm_parse_attempts = 1;
  RunningService running(TempDbPath("malformed"), options);
  v1::ScoreResponse response;
  ASSERT_TRUE(
      running.Score(Misses(static_cast<int>(bodies.size())), &response).ok());
  ASSERT_EQ(response.results_size(), static_cast<int>(bodies.size()));
  for (const v1::ScoreResult& result : response.results()) {
    EXPECT_FALSE(result.error().empty()) << result.ShortDebugString();
  }
  // Still serving, and a good answer is still taken.
  llm.set_responder([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("7");
  });
  ASSERT_TRUE(running.Score(Misses(1, "lamp"), &response).ok());
  EXPECT_EQ(response.results(0).raw_rating(), 7);
}

TEST(LlmHardeningTest, MalformedEmbeddingRepliesAreErrorsAndNothingIsCached) {
  const std::vector<std::string> bodies = {
      R"({"data":[{"index":"a","embedding":[1,0]}]})",
      R"({"data":[{"index":0,"embedding":[1e400, 0]}]})",
      R"({"data":[{"index":0,"embedding":["x"]}]})",
      R"({"data":[{"index":0,"embedding":[]}]})",
      R"({"data":[{"index":7,"embedding":[1, 0]}]})",
      R"({"data":[null]})",
      R"({"data":[{"index":0,"embedding":[0, 0]}]})",  // no direction
      R"({"data":"x"})",
  };
  std::atomic<size_t> next{0};
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    return Raw(bodies[next.fetch_add(1) % bodies.size()]);
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options;
  options.embed.base_url = llm.base_url();
  options.embed.model = "fake-embedder";
  options.embed.max_attempts = 1;
  RunningService running(TempDbPath("embed_malformed"), options);
  for (size_t i = 0; i < bodies.size(); ++i) {
    v1::EmbedRequest request;
    request.add_texts(absl::StrCat("text ", i));
    grpc::ClientContext context;
    v1::EmbedResponse response;
    const grpc::Status status =
        running.stub().Embed(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE)
        << bodies[i] << ": " << status.error_message();
  }
  EXPECT_EQ(running.service().cache().embedding_count(), 0);
}

// An answer eight times the reply limit (1 MiB) is cut off at the limit:
// an error for the query, not the whole answer held.
TEST(LlmHardeningTest, OversizedRepliesAreCutOff) {
  const std::string huge(8 << 20, ' ');
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    return Raw(absl::StrCat(R"({"choices":[{"message":{"content":"7)", huge,
                            R"("}}]})"));
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("huge"), LlmOptions(llm));
  v1::ScoreResponse response;
  ASSERT_TRUE(running.Score(Misses(1), &response).ok());
  EXPECT_TRUE(absl::StrContains(response.results(0).error(), "larger than"))
      << response.results(0).error();
  EXPECT_EQ(llm.requests(), 1);  // not retried
}

// Replies full of numbers cost time linear in their length: a megabyte of
// them parses at once (quadratically it would take minutes).
TEST(LlmHardeningTest, RatingParsingIsLinearInTheReply) {
  std::string reply;
  while (reply.size() < (1 << 20)) reply += "3 ";
  reply += "rating: 4";
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(ParseRating(reply), 4);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

TEST(LlmHardeningTest, EachCallerMayAskOnlySoManyNewPairsAMinute) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("5");
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.new_pairs_per_minute_per_caller = 10;
  RunningService running(TempDbPath("quota"), options);
  v1::ScoreResponse response;
  ASSERT_TRUE(running.Score(Misses(6, "first"), &response).ok());
  EXPECT_EQ(llm.requests(), 6);
  // Cached pairs cost nothing: asking them again is answered.
  ASSERT_TRUE(running.Score(Misses(6, "first"), &response).ok());
  grpc::ClientContext context;
  const grpc::Status refused =
      running.stub().Score(&context, Misses(6, "second"), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(absl::StartsWith(refused.error_message(), "queries: "))
      << refused.error_message();
  const auto retry = context.GetServerTrailingMetadata().find("retry-after-ms");
  ASSERT_NE(retry, context.GetServerTrailingMetadata().end());
  EXPECT_GT(std::stoi(std::string(retry->second.data(), retry->second.size())),
            0);
  EXPECT_EQ(llm.requests(), 6);  // nothing asked for the refused call
}

// 20 requests at 5 a second (5 at once, then one every 200 ms).
TEST(LlmHardeningTest, RequestsPerSecondAreCapped) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("5");
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.llm.max_requests_per_second = 5;
  options.llm_concurrency = 8;
  RunningService running(TempDbPath("rate"), options);
  const auto start = std::chrono::steady_clock::now();
  v1::ScoreResponse response;
  ASSERT_TRUE(running.Score(Misses(20), &response).ok());
  EXPECT_GE(std::chrono::steady_clock::now() - start,
            std::chrono::milliseconds(2500));
  EXPECT_EQ(llm.requests(), 20);
}

// A caller whose deadline passed gets no more LLM requests made for it:
// with one request at a time of 200 ms, a 500 ms deadline allows a few of
// its 40 pairs, not all.
TEST(LlmHardeningTest, PairsOfCallersThatGaveUpAreNotAsked) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    FakeReply reply = FakeReply::Chat("4");
    reply.delay = absl::Milliseconds(200);
    return reply;
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.llm_concurrency = 1;
  RunningService running(TempDbPath("cancel"), options);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::milliseconds(500));
  v1::ScoreResponse response;
  EXPECT_EQ(running.stub().Score(&context, Misses(40), &response).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
  absl::SleepFor(absl::Seconds(1.5));
  const int64_t asked = llm.requests();
  EXPECT_LE(asked, 6);
  absl::SleepFor(absl::Seconds(1));
  EXPECT_EQ(llm.requests(), asked);  // and none after
}

TEST(LlmHardeningTest, ReservedScorersCannotBeImportedOverByCallers) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("5");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("reserved"), LlmOptions(llm, "m1"));
  for (const std::string& scorer :
       {std::string("gpt-4 (dataset)"), std::string("GPT-4 (Dataset) "),
        std::string("m1 / rate-v1")}) {
    v1::ImportScoresRequest request;
    request.set_scorer(scorer);
    v1::ScoreRecord* record = request.add_records();
    record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    record->set_component("knife");
    record->set_concept_text("is sharp");
    record->set_rating(1);
    grpc::ClientContext context;
    v1::ImportScoresResponse response;
    const grpc::Status status =
        running.stub().ImportScores(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED)
        << scorer;
    EXPECT_TRUE(absl::StartsWith(status.error_message(), "scorer: "));
  }
  v1::ImportScoresRequest too_many;
  too_many.set_scorer("curated");
  for (int i = 0; i <= limits::kImportScoresRecords; ++i) {
    v1::ScoreRecord* record = too_many.add_records();
    record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    record->set_component(absl::StrCat("thing ", i));
    record->set_concept_text("is sharp");
    record->set_rating(3);
  }
  grpc::ClientContext context;
  v1::ImportScoresResponse response;
  const grpc::Status status =
      running.stub().ImportScores(&context, too_many, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "records: "));
  EXPECT_EQ(running.service().cache().size(), 0);
}

// The parsers on their own, on shapes the service test cannot reach.
TEST(LlmHardeningTest, ParsersAcceptOnlyTheDocumentedShapes) {
  EXPECT_EQ(*OpenAiClient::ParseCompletion(
                R"({"choices":[{"message":{"content":"8"}}]})"),
            "8");
  EXPECT_FALSE(OpenAiClient::ParseCompletion(R"({"choices":[]})").ok());
  const auto vectors = OpenAiClient::ParseEmbeddings(
      R"({"data":[{"index":1,"embedding":[0,1]},{"index":0,"embedding":[1,0]}]})",
      2);
  ASSERT_TRUE(vectors.ok()) << vectors.status();
  EXPECT_EQ((*vectors)[0], std::vector<float>({1, 0}));
  EXPECT_EQ((*vectors)[1], std::vector<float>({0, 1}));
  EXPECT_FALSE(
      OpenAiClient::ParseEmbeddings(R"({"data":[{"index":0,"embedding":[1,0]},)"
                                    R"({"index":0,"embedding":[0,1]}]})",
                                    2)
          .ok());  // the same index twice
  EXPECT_FALSE(
      OpenAiClient::ParseEmbeddings(R"({"data":[{"embedding":[1e39]}]})", 1)
          .ok());  // beyond a float
}

}  // namespace
}  // namespace taaco
