// ConceptScoringService over real gRPC on 127.0.0.1, with a real SQLite
// file and a fake OpenAI-compatible LLM server.
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "common/api/limits.h"
#include "common/server/service_host.h"
#include "common/testing/fake_llm_server.h"
#include "common/util/data_dir.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "services/concept_scoring/concept_scoring_service.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::FakeLlmServer;
using ::taaco::testing::FakeReply;
using ::testing::HasSubstr;
using ::testing::Not;

TEST(ConceptScoringTest, ImportsTheDatasetAndServesAKnownEntry) {
  const std::string data_dir = ResolveDataDir("");
  const std::string scores_dir = data_dir + "/concept_scores";
  ASSERT_TRUE(std::filesystem::exists(scores_dir)) << scores_dir;
  // Count distinct (type, item, concept) in the files independently.
  std::set<std::string> unique;
  int64_t lines = 0;
  for (const char* type : {"action", "activity", "object", "location"}) {
    std::ifstream in(absl::StrCat(scores_dir, "/", type, ".jsonl"));
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      const nlohmann::json row = nlohmann::json::parse(line);
      unique.insert(absl::StrCat(type, "|", row["item"].get<std::string>(), "|",
                                 row["concept"].get<std::string>()));
      ++lines;
    }
  }
  ConceptScoringOptions options;  // offline
  const std::string db = TempDbPath("import");
  {
    RunningService running(db, options);
    absl::StatusOr<ScoreCache::ImportCounts> first =
        running.service().ImportDirectory(scores_dir);
    ASSERT_TRUE(first.ok()) << first.status();
    EXPECT_EQ(first->written, static_cast<int64_t>(unique.size()));
    EXPECT_EQ(running.Stats().cache_entries(),
              static_cast<int64_t>(unique.size()));
    EXPECT_GT(lines,
              static_cast<int64_t>(unique.size()));  // the closet duplicates
    absl::StatusOr<ScoreCache::ImportCounts> second =
        running.service().ImportDirectory(scores_dir);
    ASSERT_TRUE(second.ok());
    EXPECT_EQ(second->written, 0);
    EXPECT_EQ(second->unchanged, static_cast<int64_t>(unique.size()));
  }
  // After a restart the entries are still there and served as CACHE.
  RunningService restarted(db, options);
  v1::ScoreResponse response;
  ASSERT_TRUE(restarted
                  .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "  Coffee ",
                                  "is a perishable item"),
                         &response)
                  .ok());
  ASSERT_EQ(response.results_size(), 1);
  EXPECT_DOUBLE_EQ(response.results(0).score(), 1.0);
  EXPECT_EQ(response.results(0).source(), v1::SCORE_SOURCE_CACHE);
  EXPECT_EQ(response.results(0).raw_rating(), 10);
  EXPECT_EQ(response.results(0).scorer(), "gpt-4 (dataset)");
}

TEST(ConceptScoringTest, AsksTheLlmOnAMissAndCachesTheAnswer) {
  FakeLlmServer llm([](const std::string& path, const nlohmann::json&) {
    EXPECT_EQ(path, "/v1/chat/completions");
    return FakeReply::Chat("Rating: 7/10");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("miss"), LlmOptions(llm));
  const v1::ScoreRequest request =
      OneQuery(v1::COMPONENT_TYPE_OBJECT, "Electric Drill",
               "can easily hurt someone without intending to");
  v1::ScoreResponse first;
  ASSERT_TRUE(running.Score(request, &first).ok());
  EXPECT_EQ(first.results(0).source(), v1::SCORE_SOURCE_LLM);
  EXPECT_DOUBLE_EQ(first.results(0).score(), 6.0 / 9.0);
  EXPECT_EQ(first.results(0).raw_rating(), 7);
  EXPECT_EQ(first.results(0).scorer(), "fake-model / rate-v1");
  ASSERT_EQ(llm.prompts().size(), 1u);
  // One independent prompt about exactly this pair, normalized.
  EXPECT_THAT(llm.prompts()[0], HasSubstr("\"electric drill\""));
  EXPECT_THAT(llm.prompts()[0], HasSubstr("can easily hurt someone"));
  EXPECT_THAT(llm.prompts()[0], HasSubstr("1 to 10"));

  v1::ScoreResponse second;
  ASSERT_TRUE(running.Score(request, &second).ok());
  EXPECT_EQ(second.results(0).source(), v1::SCORE_SOURCE_CACHE);
  EXPECT_DOUBLE_EQ(second.results(0).score(), 6.0 / 9.0);
  EXPECT_EQ(llm.requests(), 1);
}

TEST(ConceptScoringTest, GarbageIsRetriedReportedAndNeverCached) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("As an AI I have no opinion on drills.");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("garbage"), LlmOptions(llm));
  const v1::ScoreRequest request =
      OneQuery(v1::COMPONENT_TYPE_OBJECT, "drill", "is sharp");
  v1::ScoreResponse response;
  ASSERT_TRUE(running.Score(request, &response).ok());
  EXPECT_THAT(response.results(0).error(), HasSubstr("unparseable"));
  EXPECT_EQ(response.results(0).source(), v1::SCORE_SOURCE_UNSPECIFIED);
  EXPECT_EQ(llm.requests(), 2);  // llm_parse_attempts
  EXPECT_EQ(running.Stats().cache_entries(), 0);
  // Not cached: the next request asks again.
  ASSERT_TRUE(running.Score(request, &response).ok());
  EXPECT_EQ(llm.requests(), 4);
}

TEST(ConceptScoringTest, HonoursRetryAfterOn429) {
  std::atomic<int> calls{0};
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    if (calls.fetch_add(1) == 0) {
      FakeReply reply = FakeReply::Status(429, "slow down");
      reply.headers.push_back("Retry-After: 1");
      return reply;
    }
    return FakeReply::Chat("4");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("429"), LlmOptions(llm));
  const absl::Time start = absl::Now();
  v1::ScoreResponse response;
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_ACTION, "vacuuming", "is noisy"),
                 &response)
          .ok());
  const absl::Duration elapsed = absl::Now() - start;
  EXPECT_EQ(response.results(0).raw_rating(), 4);
  EXPECT_GE(elapsed, absl::Milliseconds(950));  // waited as told, not 20 ms
  EXPECT_EQ(llm.requests(), 2);
  EXPECT_EQ(running.Stats().llm_retries(), 1);
}

TEST(ConceptScoringTest, RetriesServerErrorsThenGivesUp) {
  std::atomic<int> calls{0};
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    return calls.fetch_add(1) < 2 ? FakeReply::Status(500, "boom")
                                  : FakeReply::Chat("9");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("500"), LlmOptions(llm));
  v1::ScoreResponse response;
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "knife", "is sharp"),
                 &response)
          .ok());
  EXPECT_EQ(response.results(0).raw_rating(), 9);  // third attempt succeeded
  EXPECT_EQ(llm.requests(), 3);

  llm.set_responder([](const std::string&, const nlohmann::json&) {
    return FakeReply::Status(503, "down");
  });
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "fork", "is sharp"),
                 &response)
          .ok());
  EXPECT_THAT(response.results(0).error(), HasSubstr("503"));
  EXPECT_EQ(llm.requests(), 6);  // 3 more attempts, then it gave up

  EXPECT_EQ(running.Stats().llm_failures(), 1);
  EXPECT_EQ(running.Stats().cache_entries(), 1);  // only the knife

  // An endpoint that talks at length (echoing a prompt, say) is not
  // repeated to the caller: the status and a short printable excerpt.
  llm.set_responder([](const std::string&, const nlohmann::json&) {
    return FakeReply::Status(
        400, std::string("bad request \x01 ") + std::string(4000, 'x') +
                 " the prompt was: rate the kitchen knife of household 12");
  });
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "spoon", "is sharp"),
                 &response)
          .ok());
  const std::string& error = response.results(0).error();
  EXPECT_TRUE(absl::StartsWith(error, "INVALID_ARGUMENT: ")) << error;
  EXPECT_THAT(error, HasSubstr("400"));
  EXPECT_LE(error.size(), 140u) << error;
  EXPECT_THAT(error, Not(HasSubstr("household")));
  EXPECT_THAT(error, Not(HasSubstr("\x01")));
  EXPECT_EQ(running.Stats().llm_failures(), 2);
}

TEST(ConceptScoringTest, HangingLlmTimesOutAsAnError) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    FakeReply reply;
    reply.hang = true;
    return reply;
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.llm.request_timeout = absl::Milliseconds(300);
  options.llm.max_attempts = 2;
  RunningService running(TempDbPath("hang"), options);
  const absl::Time start = absl::Now();
  v1::ScoreResponse response;
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "mug", "is fragile"),
                 &response)
          .ok());
  EXPECT_THAT(response.results(0).error(), HasSubstr("timed out"));
  EXPECT_LT(absl::Now() - start, absl::Seconds(5));
  EXPECT_EQ(running.Stats().cache_entries(), 0);
}

TEST(ConceptScoringTest, ConcurrentIdenticalMissesAskTheLlmOnce) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    FakeReply reply = FakeReply::Chat("5");
    reply.delay = absl::Milliseconds(300);
    return reply;
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("single_flight"), LlmOptions(llm));
  std::vector<std::thread> clients;
  std::atomic<int> fives{0};
  for (int i = 0; i < 100; ++i) {
    clients.emplace_back([&] {
      v1::ScoreResponse response;
      if (running
              .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "kettle", "gets hot"),
                     &response)
              .ok() &&
          response.results(0).raw_rating() == 5) {
        fives.fetch_add(1);
      }
    });
  }
  for (std::thread& client : clients) client.join();
  EXPECT_EQ(fives.load(), 100);
  EXPECT_EQ(llm.requests(), 1);
}

TEST(ConceptScoringTest, DistinctMissesRunInParallelWithinTheBound) {
  absl::Mutex mutex;
  int in_flight = 0;
  int peak = 0;
  FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    {
      absl::MutexLock lock(&mutex);
      peak = std::max(peak, ++in_flight);
    }
    absl::SleepFor(absl::Milliseconds(100));
    {
      absl::MutexLock lock(&mutex);
      --in_flight;
    }
    return FakeReply::Chat("3");
  });
  ASSERT_TRUE(llm.Start().ok());
  ConceptScoringOptions options = LlmOptions(llm);
  options.llm_concurrency = 8;
  RunningService running(TempDbPath("parallel"), options);
  v1::ScoreRequest request;
  for (int i = 0; i < 40; ++i) {
    v1::ScoreQuery* query = request.add_queries();
    query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    query->set_component(absl::StrCat("item ", i));
    query->set_concept_text("is heavy");
  }
  v1::ScoreResponse response;
  ASSERT_TRUE(running.Score(request, &response).ok());
  for (const v1::ScoreResult& result : response.results()) {
    EXPECT_EQ(result.raw_rating(), 3) << result.error();
  }
  absl::MutexLock lock(&mutex);
  EXPECT_EQ(peak, 8);  // parallel, and never more than the bound
  EXPECT_EQ(llm.requests(), 40);
}

TEST(ConceptScoringTest, CacheSurvivesRestartAndAModelChangeMisses) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json& body) {
    return FakeReply::Chat(body["model"] == "model-a" ? "8" : "2");
  });
  ASSERT_TRUE(llm.Start().ok());
  const std::string db = TempDbPath("restart");
  const v1::ScoreRequest request =
      OneQuery(v1::COMPONENT_TYPE_LOCATION, "kitchen", "is a shared space");
  {
    RunningService running(db, LlmOptions(llm, "model-a"));
    v1::ScoreResponse response;
    ASSERT_TRUE(running.Score(request, &response).ok());
    EXPECT_EQ(response.results(0).raw_rating(), 8);
  }
  EXPECT_EQ(llm.requests(), 1);
  {
    RunningService running(db, LlmOptions(llm, "model-a"));
    v1::ScoreResponse response;
    ASSERT_TRUE(running.Score(request, &response).ok());
    EXPECT_EQ(response.results(0).source(), v1::SCORE_SOURCE_CACHE);
    EXPECT_EQ(response.results(0).raw_rating(), 8);
    EXPECT_EQ(llm.requests(), 1);
  }
  RunningService switched(db, LlmOptions(llm, "model-b"));
  v1::ScoreResponse response;
  ASSERT_TRUE(switched.Score(request, &response).ok());
  EXPECT_EQ(response.results(0).source(), v1::SCORE_SOURCE_LLM);
  EXPECT_EQ(response.results(0).raw_rating(), 2);
  EXPECT_EQ(response.results(0).scorer(), "model-b / rate-v1");
  EXPECT_EQ(llm.requests(), 2);
}

TEST(ConceptScoringTest, BadInputNamesTheFieldAndStoresNothing) {
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("5");
  });
  ASSERT_TRUE(llm.Start().ok());
  RunningService running(TempDbPath("bad_input"), LlmOptions(llm));
  struct Case {
    v1::ScoreRequest request;
    std::string field;
  };
  std::vector<Case> cases;
  cases.push_back({v1::ScoreRequest(), "queries"});
  cases.push_back({OneQuery(v1::COMPONENT_TYPE_OBJECT, "", "is sharp"),
                   "queries[0].component"});
  cases.push_back({OneQuery(v1::COMPONENT_TYPE_OBJECT, "knife", "   "),
                   "queries[0].concept_text"});
  cases.push_back(
      {OneQuery(v1::COMPONENT_TYPE_UNSPECIFIED, "knife", "is sharp"),
       "queries[0].component_type"});
  cases.push_back(
      {OneQuery(static_cast<v1::ComponentType>(99), "knife", "is sharp"),
       "queries[0].component_type"});
  cases.push_back({OneQuery(v1::COMPONENT_TYPE_OBJECT,
                            std::string(10 << 20, 'x'), "is sharp"),
                   "queries[0].component"});
  v1::ScoreRequest too_many;
  for (int i = 0; i <= limits::kScoreQueries; ++i) {
    *too_many.add_queries() =
        OneQuery(v1::COMPONENT_TYPE_OBJECT, "knife", "is sharp").queries(0);
  }
  cases.push_back({too_many, "queries"});
  // A valid query before an invalid one: the whole call fails, nothing asked.
  v1::ScoreRequest mixed =
      OneQuery(v1::COMPONENT_TYPE_OBJECT, "knife", "is sharp");
  *mixed.add_queries() =
      OneQuery(v1::COMPONENT_TYPE_OBJECT, "", "x").queries(0);
  cases.push_back({mixed, "queries[1].component"});

  for (const Case& c : cases) {
    v1::ScoreResponse response;
    grpc::ClientContext context;
    const grpc::Status status =
        running.stub().Score(&context, c.request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << c.field;
    EXPECT_TRUE(absl::StartsWith(status.error_message(), c.field + ":"))
        << status.error_message() << " vs " << c.field;
  }
  EXPECT_EQ(llm.requests(), 0);
  EXPECT_EQ(running.Stats().cache_entries(), 0);

  v1::ImportScoresRequest import;
  import.set_scorer("manual");
  v1::ScoreRecord* record = import.add_records();
  record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  record->set_component("knife");
  record->set_concept_text("is sharp");
  record->set_rating(11);
  grpc::ClientContext context;
  v1::ImportScoresResponse imported;
  const grpc::Status status =
      running.stub().ImportScores(&context, import, &imported);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("records[0].rating"));
  EXPECT_EQ(running.Stats().cache_entries(), 0);
}

TEST(ConceptScoringTest, OfflineMissesAreEstimatedFromSimilarComponents) {
  // Ratings imported under a scorer of the operator's that is trusted for
  // hits (the dataset's own name is reserved for --import_scores).
  ConceptScoringOptions options;
  options.trusted_scorers = {"curated ratings"};
  RunningService running(TempDbPath("estimate"), options);
  v1::ImportScoresRequest import;
  import.set_scorer("curated ratings");
  auto add = [&](const std::string& component, const std::string& concept_text,
                 int rating) {
    v1::ScoreRecord* record = import.add_records();
    record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    record->set_component(component);
    record->set_concept_text(concept_text);
    record->set_rating(rating);
  };
  add("mug", "is fragile", 10);
  add("glass bowl", "is fragile", 10);
  add("pillow", "is fragile", 1);
  add("blanket", "is fragile", 1);
  {
    grpc::ClientContext context;
    v1::ImportScoresResponse imported;
    ASSERT_TRUE(running.stub().ImportScores(&context, import, &imported).ok());
    EXPECT_EQ(imported.written(), 4);
  }
  v1::ScoreResponse response;
  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "steel mug", "is fragile"),
                 &response)
          .ok());
  const v1::ScoreResult& near = response.results(0);
  EXPECT_EQ(near.source(), v1::SCORE_SOURCE_ESTIMATED);
  EXPECT_EQ(near.scorer(), "estimator");
  ASSERT_GE(near.neighbours_size(), 1);
  EXPECT_EQ(near.neighbours(0).component(), "mug");
  EXPECT_GT(near.score(), 0.8);  // borrowed from the mug, not the mean 0.5

  ASSERT_TRUE(
      running
          .Score(OneQuery(v1::COMPONENT_TYPE_OBJECT, "xylophone", "is fragile"),
                 &response)
          .ok());
  EXPECT_EQ(response.results(0).source(), v1::SCORE_SOURCE_ESTIMATED);
  EXPECT_EQ(response.results(0).neighbours_size(), 0);
  EXPECT_DOUBLE_EQ(response.results(0).score(), 0.5);  // the concept's mean
  EXPECT_EQ(running.Stats().cache_entries(), 4);  // estimates are not cached
  EXPECT_EQ(running.Stats().estimated(), 2);
}

TEST(ConceptScoringTest, RemoteEmbeddingsAreCachedByTextAndEmbedder) {
  FakeLlmServer embeddings(
      [](const std::string& path, const nlohmann::json& body) {
        EXPECT_EQ(path, "/v1/embeddings");
        std::vector<std::vector<float>> vectors;
        for (size_t i = 0; i < body["input"].size(); ++i)
          vectors.push_back({3.0f, 4.0f});
        return FakeReply::Embeddings(vectors);
      });
  ASSERT_TRUE(embeddings.Start().ok());
  ConceptScoringOptions options;
  options.embed.base_url = embeddings.base_url();
  options.embed.model = "fake-embed";
  const std::string db = TempDbPath("embed");
  v1::EmbedRequest request;
  request.add_texts("is sharp");
  request.add_texts("Is  Sharp");
  request.add_texts("is fragile");
  for (int round = 0; round < 2; ++round) {
    RunningService running(db, options);
    grpc::ClientContext context;
    v1::EmbedResponse response;
    ASSERT_TRUE(running.stub().Embed(&context, request, &response).ok());
    EXPECT_EQ(response.embedder(), "fake-embed");
    EXPECT_EQ(response.dimension(), 2);
    ASSERT_EQ(response.embeddings_size(), 3);
    EXPECT_FLOAT_EQ(response.embeddings(0).values(0), 0.6f);  // normalized
    EXPECT_FLOAT_EQ(response.embeddings(0).values(1), 0.8f);
  }
  EXPECT_EQ(embeddings.requests(), 1);  // second round (after restart) cached
}

}  // namespace
}  // namespace taaco
