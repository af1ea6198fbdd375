// Personalization's ScoreFetcher against the real concept-scoring binary
// (SQLite cache, fake OpenAI-compatible LLM): the per-task path Predict uses
// answers in RequiredScores order and shares its local map with the general
// path, so a warm Predict needs no scoring call.
#include "services/personalization/score_fetcher.h"

#include <atomic>
#include <cmath>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/testing/fake_llm_server.h"
#include "common/testing/service_process.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/support/client_interceptor.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

using ::taaco::testing::FakeLlmServer;
using ::taaco::testing::FakeReply;
using ::taaco::testing::ServiceProcess;

// Counts the Score calls made on a channel and the queries they carried:
// the calls themselves go to the real service.
class ScoreCallCounter {
 public:
  struct Counts {
    int calls = 0;
    int queries = 0;
  };
  Counts counts() const {
    absl::MutexLock lock(&mutex_);
    return counts_;
  }
  std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>
  Factory() {
    return std::make_unique<InterceptorFactory>(this);
  }

 private:
  class Interceptor : public grpc::experimental::Interceptor {
   public:
    explicit Interceptor(ScoreCallCounter* counter) : counter_(counter) {}
    void Intercept(
        grpc::experimental::InterceptorBatchMethods* methods) override {
      if (methods->QueryInterceptionHookPoint(
              grpc::experimental::InterceptionHookPoints::PRE_SEND_MESSAGE)) {
        const auto* request =
            static_cast<const v1::ScoreRequest*>(methods->GetSendMessage());
        absl::MutexLock lock(&counter_->mutex_);
        ++counter_->counts_.calls;
        counter_->counts_.queries += request->queries_size();
      }
      methods->Proceed();
    }

   private:
    ScoreCallCounter* counter_;
  };
  class InterceptorFactory
      : public grpc::experimental::ClientInterceptorFactoryInterface {
   public:
    explicit InterceptorFactory(ScoreCallCounter* counter)
        : counter_(counter) {}
    grpc::experimental::Interceptor* CreateClientInterceptor(
        grpc::experimental::ClientRpcInfo* info) override {
      if (std::string(info->method()) != "/taaco.v1.ConceptScoring/Score") {
        return nullptr;
      }
      return new Interceptor(counter_);
    }

   private:
    ScoreCallCounter* counter_;
  };

  mutable absl::Mutex mutex_;
  Counts counts_ ABSL_GUARDED_BY(mutex_);
};

// Damages the scores of the first `calls` Score responses on a channel in
// transit (NaN, infinity, outside [0, 1]): a dependency gone wrong, which
// the real service never does.
class ScoreDamager {
 public:
  explicit ScoreDamager(int calls) : left_(calls) {}
  std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>
  Factory() {
    return std::make_unique<InterceptorFactory>(this);
  }

 private:
  class Interceptor : public grpc::experimental::Interceptor {
   public:
    explicit Interceptor(ScoreDamager* damager) : damager_(damager) {}
    void Intercept(
        grpc::experimental::InterceptorBatchMethods* methods) override {
      if (methods->QueryInterceptionHookPoint(
              grpc::experimental::InterceptionHookPoints::POST_RECV_MESSAGE) &&
          damager_->left_.fetch_sub(1) > 0) {
        auto* response =
            static_cast<v1::ScoreResponse*>(methods->GetRecvMessage());
        const double bad[] = {std::nan(""), HUGE_VAL, -0.5, 1.5};
        for (int i = 0; i < response->results_size(); ++i) {
          response->mutable_results(i)->set_score(bad[i % 4]);
        }
      }
      methods->Proceed();
    }

   private:
    ScoreDamager* damager_;
  };
  class InterceptorFactory
      : public grpc::experimental::ClientInterceptorFactoryInterface {
   public:
    explicit InterceptorFactory(ScoreDamager* damager) : damager_(damager) {}
    grpc::experimental::Interceptor* CreateClientInterceptor(
        grpc::experimental::ClientRpcInfo* info) override {
      if (std::string(info->method()) != "/taaco.v1.ConceptScoring/Score") {
        return nullptr;
      }
      return new Interceptor(damager_);
    }

   private:
    ScoreDamager* damager_;
  };
  std::atomic<int> left_;
};

class ScoreFetcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // A rating that depends on the pair, so that order mistakes show.
    llm_ = std::make_unique<FakeLlmServer>(
        [](const std::string&, const nlohmann::json& body) {
          const std::string prompt = body.dump();
          return FakeReply::Chat(
              absl::StrCat(1 + std::hash<std::string>()(prompt) % 10));
        });
    ASSERT_TRUE(llm_->Start().ok());
    auto scoring = ServiceProcess::Start(
        "taaco-concept-scoring",
        {absl::StrCat("--llm_base_url=", llm_->base_url()),
         "--llm_model=fake-model", "--llm_initial_backoff_ms=10"});
    ASSERT_TRUE(scoring.ok()) << scoring.status();
    scoring_ = *std::move(scoring);
    stub_ = v1::ConceptScoring::NewStub(grpc::CreateChannel(
        scoring_->address(), grpc::InsecureChannelCredentials()));
    user_ = testing::MakeSyntheticUser();
    auto trainer = ModelTrainer::Create(ModelConfig::Default(),
                                        user_.vocabulary, embedder_);
    ASSERT_TRUE(trainer.ok()) << trainer.status();
    auto model = ServedModel::FromSnapshot((*trainer)->snapshot(), &embedder_);
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = *std::move(model);
    // Two objects, one spelled the way a robot might send it.
    task_.action = "Moving the  Towel";
    task_.activity = "tidying up";
    task_.objects = {"towel", "Wine Glass "};
    task_.locations = {"kitchen"};
  }

  std::unique_ptr<FakeLlmServer> llm_;
  std::unique_ptr<ServiceProcess> scoring_;
  std::unique_ptr<v1::ConceptScoring::Stub> stub_;
  testing::SyntheticUser user_;
  HashedNgramEmbedder embedder_;
  std::unique_ptr<const ServedModel> model_;
  Task task_;
};

TEST_F(ScoreFetcherTest, TaskPathMatchesThePairPathAndStaysWarm) {
  const std::vector<ConceptPair> pairs = model_->RequiredScores(task_);
  ASSERT_GT(pairs.size(), 4u);
  const ScoreFetcher::ConceptKeys keys(*model_);

  ScoreFetcher by_pairs(stub_.get(), absl::Seconds(20));
  auto expected = by_pairs.Fetch(pairs, /*cache_only=*/false);
  ASSERT_TRUE(expected.ok()) << expected.status();
  EXPECT_FALSE(expected->any_estimated);
  ASSERT_EQ(expected->in_order.size(), pairs.size());

  ScoreFetcher by_task(stub_.get(), absl::Seconds(20));
  auto cold = by_task.FetchForTask(task_, keys, /*cache_only=*/false);
  ASSERT_TRUE(cold.ok()) << cold.status();
  EXPECT_EQ(cold->in_order, expected->in_order);
  // The ratings differ between pairs, so equal vectors mean the same order.
  EXPECT_NE(*std::min_element(cold->in_order.begin(), cold->in_order.end()),
            *std::max_element(cold->in_order.begin(), cold->in_order.end()));

  // With concept-scoring gone, both fetchers still answer both ways: the
  // two paths build the same keys.
  ASSERT_EQ(scoring_->Stop(), 0);
  for (ScoreFetcher* fetcher : {&by_pairs, &by_task}) {
    auto warm_task = fetcher->FetchForTask(task_, keys, false);
    ASSERT_TRUE(warm_task.ok()) << warm_task.status();
    EXPECT_EQ(warm_task->in_order, expected->in_order);
    auto warm_pairs = fetcher->Fetch(pairs, false);
    ASSERT_TRUE(warm_pairs.ok()) << warm_pairs.status();
    EXPECT_EQ(warm_pairs->in_order, expected->in_order);
  }
  // A new item does need concept-scoring, which is down.
  Task other = task_;
  other.objects.push_back("electric drill");
  auto unavailable = by_task.FetchForTask(other, keys, false);
  EXPECT_EQ(unavailable.status().code(), absl::StatusCode::kUnavailable);
}

// Scores outside [0, 1] from concept-scoring never reach a model: those
// pairs are asked again (cache only), and the answer is what an undamaged
// channel gives.
TEST_F(ScoreFetcherTest, ScoresOutsideTheUnitIntervalAreNeverUsed) {
  ScoreDamager damager(/*calls=*/1);
  std::vector<
      std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>>
      interceptors;
  interceptors.push_back(damager.Factory());
  auto stub = v1::ConceptScoring::NewStub(
      grpc::experimental::CreateCustomChannelWithInterceptors(
          scoring_->address(), grpc::InsecureChannelCredentials(),
          grpc::ChannelArguments(), std::move(interceptors)));
  ScoreFetcher fetcher(stub.get(), absl::Seconds(20));
  const std::vector<ConceptPair> pairs = model_->RequiredScores(task_);
  absl::StatusOr<ScoreFetcher::Scores> scores =
      fetcher.Fetch(pairs, /*cache_only=*/false);
  ASSERT_TRUE(scores.ok()) << scores.status();
  for (double score : scores->in_order) {
    EXPECT_TRUE(score >= 0.0 && score <= 1.0) << score;
  }
  ScoreFetcher clean(stub_.get(), absl::Seconds(20));
  EXPECT_EQ(scores->in_order, clean.Fetch(pairs, false)->in_order);
}

// The two steps Predict uses to keep LLM waits off gRPC's threads.
TEST_F(ScoreFetcherTest, LookUpTaskReportsWhatIsMissingAndFetchRestFillsIt) {
  const std::vector<ConceptPair> pairs = model_->RequiredScores(task_);
  const ScoreFetcher::ConceptKeys keys(*model_);
  ScoreFetcher reference(stub_.get(), absl::Seconds(20));
  auto expected = reference.Fetch(pairs, /*cache_only=*/false);
  ASSERT_TRUE(expected.ok()) << expected.status();

  ScoreFetcher fetcher(stub_.get(), absl::Seconds(20));
  ScoreFetcher::TaskScores cold = fetcher.LookUpTask(task_, keys);
  EXPECT_FALSE(cold.complete());
  ASSERT_EQ(cold.missing.size(), pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_EQ(cold.missing[i].item, pairs[cold.slots[i]].item);
    EXPECT_EQ(cold.missing[i].concept_text, pairs[cold.slots[i]].concept_text);
  }
  ASSERT_TRUE(fetcher.FetchRest(cold, /*cache_only=*/false).ok());
  EXPECT_TRUE(cold.complete());
  EXPECT_EQ(cold.scores.in_order, expected->in_order);

  ScoreFetcher::TaskScores warm = fetcher.LookUpTask(task_, keys);
  EXPECT_TRUE(warm.complete());
  EXPECT_EQ(warm.scores.in_order, expected->in_order);

  // One new object: only its pairs are missing, in their places.
  Task other = task_;
  other.objects.push_back("electric drill");
  const std::vector<ConceptPair> other_pairs = model_->RequiredScores(other);
  ScoreFetcher::TaskScores partial = fetcher.LookUpTask(other, keys);
  ASSERT_EQ(partial.missing.size(),
            user_.vocabulary.ConceptsOf(ComponentType::kObject).size());
  for (size_t i = 0; i < partial.missing.size(); ++i) {
    EXPECT_EQ(partial.missing[i].item, "electric drill");
    EXPECT_EQ(other_pairs[partial.slots[i]].item, "electric drill");
  }
  ASSERT_TRUE(fetcher.FetchRest(partial, /*cache_only=*/false).ok());
  auto direct = reference.Fetch(other_pairs, /*cache_only=*/false);
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_EQ(partial.scores.in_order, direct->in_order);
}

// The local map is bounded by pairs: when a new item's pairs would pass the
// bound, it starts over with them, and evicted pairs come back from
// concept-scoring with the same scores.
TEST_F(ScoreFetcherTest, LocalMapStartsOverAtItsBound) {
  const std::vector<ConceptPair> pairs = model_->RequiredScores(task_);
  const ScoreFetcher::ConceptKeys keys(*model_);
  ScoreFetcher fetcher(stub_.get(), absl::Seconds(20),
                       /*max_local_entries=*/pairs.size());
  ScoreFetcher::TaskScores first = fetcher.LookUpTask(task_, keys);
  ASSERT_TRUE(fetcher.FetchRest(first, /*cache_only=*/false).ok());
  EXPECT_TRUE(fetcher.LookUpTask(task_, keys).complete());

  Task other = task_;
  other.objects = {"electric drill"};
  ScoreFetcher::TaskScores second = fetcher.LookUpTask(other, keys);
  ASSERT_FALSE(second.complete());
  const size_t new_pairs = second.missing.size();
  ASSERT_TRUE(fetcher.FetchRest(second, /*cache_only=*/false).ok());
  EXPECT_TRUE(second.complete());
  // Only the new item's pairs are local now.
  const ScoreFetcher::TaskScores after = fetcher.LookUpTask(other, keys);
  EXPECT_EQ(after.missing.size(),
            model_->RequiredScores(other).size() - new_pairs);
  for (const ConceptPair& pair : after.missing) {
    EXPECT_NE(pair.item, "electric drill");
  }
  const ScoreFetcher::TaskScores evicted = fetcher.LookUpTask(task_, keys);
  EXPECT_EQ(evicted.missing.size(), pairs.size());

  auto again = fetcher.FetchForTask(task_, keys, /*cache_only=*/false);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->in_order, first.scores.in_order);
}

// A PredictBatch's items, cold: what they miss is fetched in one call that
// asks for each distinct pair once, and every item gets the scores a
// fetch of its own would have given it.
TEST_F(ScoreFetcherTest, SeveralLookupsAreFetchedInOneCall) {
  ScoreCallCounter counter;
  std::vector<
      std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>>
      interceptors;
  interceptors.push_back(counter.Factory());
  auto counted_stub = v1::ConceptScoring::NewStub(
      grpc::experimental::CreateCustomChannelWithInterceptors(
          scoring_->address(), grpc::InsecureChannelCredentials(),
          grpc::ChannelArguments(), std::move(interceptors)));
  const ScoreFetcher::ConceptKeys keys(*model_);
  Task other = task_;  // shares every item but one with task_
  other.objects.push_back("electric drill");
  Task same_as_first = task_;  // the same task again, as in a routine

  ScoreFetcher fetcher(counted_stub.get(), absl::Seconds(20));
  ScoreFetcher::TaskScores first = fetcher.LookUpTask(task_, keys);
  ScoreFetcher::TaskScores second = fetcher.LookUpTask(other, keys);
  ScoreFetcher::TaskScores third = fetcher.LookUpTask(same_as_first, keys);
  ASSERT_FALSE(first.complete());
  ScoreFetcher::TaskScores* partials[] = {&first, &second, &third};
  ASSERT_TRUE(fetcher.FetchRest(partials, /*cache_only=*/false).ok());
  EXPECT_EQ(counter.counts().calls, 1);
  // Every pair of `other` is distinct and covers task_'s.
  EXPECT_EQ(counter.counts().queries,
            static_cast<int>(model_->RequiredScores(other).size()));
  EXPECT_TRUE(first.complete());
  EXPECT_TRUE(second.complete());
  EXPECT_TRUE(third.complete());

  ScoreFetcher reference(stub_.get(), absl::Seconds(20));
  auto expected_first =
      reference.Fetch(model_->RequiredScores(task_), /*cache_only=*/false);
  auto expected_second =
      reference.Fetch(model_->RequiredScores(other), /*cache_only=*/false);
  ASSERT_TRUE(expected_first.ok()) << expected_first.status();
  ASSERT_TRUE(expected_second.ok()) << expected_second.status();
  EXPECT_EQ(first.scores.in_order, expected_first->in_order);
  EXPECT_EQ(second.scores.in_order, expected_second->in_order);
  EXPECT_EQ(third.scores.in_order, expected_first->in_order);
  EXPECT_FALSE(second.scores.any_estimated);

  // Warm now: nothing is missing, and nothing is asked for.
  ScoreFetcher::TaskScores warm = fetcher.LookUpTask(other, keys);
  EXPECT_TRUE(warm.complete());
  ScoreFetcher::TaskScores* warm_partials[] = {&warm};
  ASSERT_TRUE(fetcher.FetchRest(warm_partials, /*cache_only=*/false).ok());
  EXPECT_EQ(counter.counts().calls, 1);
  EXPECT_EQ(warm.scores.in_order, expected_second->in_order);
}

TEST_F(ScoreFetcherTest, ModelsWithoutConceptsNeedNoScores) {
  ModelConfig config = ModelConfig::Default();
  config.use_concepts = false;
  auto trainer = ModelTrainer::Create(config, user_.vocabulary, embedder_);
  ASSERT_TRUE(trainer.ok()) << trainer.status();
  auto model = ServedModel::FromSnapshot((*trainer)->snapshot(), &embedder_);
  ASSERT_TRUE(model.ok()) << model.status();
  ScoreFetcher fetcher(stub_.get(), absl::Seconds(20));
  ASSERT_EQ(scoring_->Stop(), 0);
  auto scores = fetcher.FetchForTask(task_, ScoreFetcher::ConceptKeys(**model),
                                     /*cache_only=*/false);
  ASSERT_TRUE(scores.ok()) << scores.status();
  EXPECT_TRUE(scores->in_order.empty());
}

}  // namespace
}  // namespace taaco
