// The three service binaries on 127.0.0.1 with real SQLite files: feedback
// in, retrained model, Predict out; durability, downstream failures,
// concurrency and isolation between users.
#include <sys/wait.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>
#include <thread>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/model/prediction.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/testing/fake_llm_server.h"
#include "common/testing/taaco_stack.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::GiveSmallVocabulary;
using ::taaco::testing::In;
using ::taaco::testing::SmallTask;
using ::taaco::testing::Submit;
using ::taaco::testing::TaacoStack;
using ::taaco::testing::WaitForModel;
using ::testing::HasSubstr;
using Service = TaacoStack::Service;

class EndToEndTest : public ::testing::Test {
 protected:
  static std::string DataDir() { return ResolveDataDir(""); }

  std::unique_ptr<TaacoStack> StartStack(
      bool import_scores, std::vector<std::string> feedback_flags = {}) {
    return testing::StartTestStack(import_scores, std::move(feedback_flags));
  }
};

TEST_F(EndToEndTest, InvalidFeedbackNamesTheFieldAndStoresNothing) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "val");
  const v1::SubmitFeedbackRequest good =
      SmallTask("val", 1, v1::ADAPTATION_DO_NOW);
  struct Case {
    std::function<void(v1::SubmitFeedbackRequest&)> mutate;
    std::string field;
  };
  const std::vector<Case> cases = {
      {[](auto& r) { r.set_user_id(""); }, "user_id"},
      {[](auto& r) { r.set_client_request_id(""); }, "client_request_id"},
      {[](auto& r) { r.mutable_task()->set_action("  "); }, "task.action"},
      {[](auto& r) { r.mutable_task()->clear_activity(); }, "task.activity"},
      {[](auto& r) { r.mutable_task()->clear_objects(); }, "task.objects"},
      {[](auto& r) { r.mutable_task()->clear_locations(); }, "task.locations"},
      {[](auto& r) { r.clear_preferences(); }, "preferences"},
      {[](auto& r) {
         r.mutable_preferences(0)->set_adaptation(v1::ADAPTATION_UNSPECIFIED);
       },
       "preferences[0].adaptation"},
      {[](auto& r) {
         r.mutable_preferences(0)->add_conditions("user is on the moon");
       },
       "preferences[0].conditions[0]"},
      {[](auto& r) {
         r.mutable_preferences(0)->mutable_explanations(0)->set_component(
             "sofa");
       },
       "preferences[0].explanations[0].component"},
      {[](auto& r) {
         r.mutable_preferences(0)->mutable_explanations(0)->set_concept_text(
             "is purple");
       },
       "preferences[0].explanations[0].concept_text"},
      {[](auto& r) {
         r.mutable_preferences(0)->mutable_explanations(0)->set_component_type(
             v1::COMPONENT_TYPE_UNSPECIFIED);
       },
       "preferences[0].explanations[0].component_type"},
      {[](auto& r) {
         r.mutable_task()->set_action(std::string(limits::kTextBytes + 1, 'a'));
       },
       "task.action"},
  };
  for (const Case& c : cases) {
    v1::SubmitFeedbackRequest request = good;
    c.mutate(request);
    v1::SubmitFeedbackResponse response;
    const grpc::Status status = Submit(*clients.feedback, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << c.field;
    EXPECT_TRUE(absl::StartsWith(status.error_message(), c.field + ":"))
        << status.error_message() << " should name " << c.field;
  }
  // A submission larger than any legal one is refused for its size,
  // before it is parsed.
  {
    v1::SubmitFeedbackRequest request = good;
    request.mutable_task()->set_action(std::string(10 << 20, 'a'));
    v1::SubmitFeedbackResponse response;
    const grpc::Status status = Submit(*clients.feedback, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_TRUE(absl::StartsWith(status.error_message(), "request: "))
        << status.error_message();
  }
  // Only the import's one task is stored.
  grpc::ClientContext context;
  v1::ListFeedbackRequest list;
  list.set_user_id("val");
  v1::ListFeedbackResponse listed;
  ASSERT_TRUE(clients.feedback->ListFeedback(&context, list, &listed).ok());
  EXPECT_EQ(listed.feedback_size(), 1);

  // A concept the request itself adds is accepted, and extends the vocabulary.
  v1::SubmitFeedbackRequest with_new = good;
  with_new.mutable_preferences(0)->mutable_explanations(0)->set_concept_text(
      "is a tool");
  v1::ConceptDefinition* definition = with_new.add_new_concepts();
  definition->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  definition->set_concept_text("is a tool");
  v1::SubmitFeedbackResponse response;
  ASSERT_TRUE(Submit(*clients.feedback, with_new, &response).ok());
  grpc::ClientContext vocabulary_context;
  v1::GetVocabularyRequest vocabulary_request;
  vocabulary_request.set_user_id("val");
  v1::Vocabulary vocabulary;
  ASSERT_TRUE(
      clients.feedback
          ->GetVocabulary(&vocabulary_context, vocabulary_request, &vocabulary)
          .ok());
  EXPECT_THAT(vocabulary.object_concepts(), ::testing::Contains("is a tool"));
}

TEST_F(EndToEndTest,
       RepeatedClientRequestIdStoresOnceAndBurstsRetrainOnceOrTwice) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "burst");
  ASSERT_TRUE(WaitForModel(*clients.personalization, "burst", 1).ok());
  // 20 submissions in a burst, each sent twice (a client retrying).
  std::set<std::string> ids;
  for (int i = 0; i < 20; ++i) {
    const v1::SubmitFeedbackRequest request = SmallTask(
        "burst", i,
        i % 2 == 0 ? v1::ADAPTATION_NO_ACTION : v1::ADAPTATION_DO_NOW);
    v1::SubmitFeedbackResponse first, second;
    ASSERT_TRUE(Submit(*clients.feedback, request, &first).ok());
    ASSERT_TRUE(Submit(*clients.feedback, request, &second).ok());
    EXPECT_FALSE(first.duplicate());
    EXPECT_TRUE(second.duplicate());
    EXPECT_EQ(first.feedback_id(), second.feedback_id());
    ids.insert(first.feedback_id());
  }
  EXPECT_EQ(ids.size(), 20u);
  absl::StatusOr<v1::ModelInfo> info =
      WaitForModel(*clients.personalization, "burst", 21);
  ASSERT_TRUE(info.ok()) << info.status();
  // Version 1 was the import's; the burst added one or two retrainings.
  EXPECT_LE(info->model_version(), 3);
}

TEST_F(EndToEndTest, AcknowledgedFeedbackSurvivesKill9) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  constexpr int kWriters = 4;
  for (int w = 0; w < kWriters; ++w) {
    GiveSmallVocabulary(*clients.feedback, absl::StrCat("durable-", w));
  }
  absl::Mutex mutex;
  std::map<std::string, std::string> acknowledged;  // client id -> feedback id
  std::atomic<bool> stop{false};
  std::vector<std::thread> writers;
  for (int w = 0; w < kWriters; ++w) {
    writers.emplace_back([&, w] {
      const std::string user = absl::StrCat("durable-", w);
      for (int i = 0; !stop.load() && i < 100000; ++i) {
        v1::SubmitFeedbackRequest request =
            SmallTask(user, i, v1::ADAPTATION_REMIND);
        v1::SubmitFeedbackResponse response;
        if (!Submit(*clients.feedback, request, &response).ok()) break;
        absl::MutexLock lock(&mutex);
        acknowledged[request.client_request_id()] = response.feedback_id();
      }
    });
  }
  absl::SleepFor(absl::Milliseconds(700));
  stack->Kill(Service::kFeedback);
  stop.store(true);
  for (std::thread& writer : writers) writer.join();
  ASSERT_GT(acknowledged.size(), 20u);
  ASSERT_TRUE(stack->Restart(Service::kFeedback).ok());

  std::map<std::string, std::string> stored;
  for (int w = 0; w < kWriters; ++w) {
    std::string token;
    do {
      grpc::ClientContext context;
      context.set_deadline(In(10));
      v1::ListFeedbackRequest request;
      request.set_user_id(absl::StrCat("durable-", w));
      request.set_page_size(1000);
      request.set_page_token(token);
      v1::ListFeedbackResponse page;
      ASSERT_TRUE(
          clients.feedback->ListFeedback(&context, request, &page).ok());
      for (const v1::Feedback& record : page.feedback()) {
        if (absl::StartsWith(record.client_request_id(), "import-")) continue;
        EXPECT_TRUE(
            stored.emplace(record.client_request_id(), record.feedback_id())
                .second)
            << "stored twice: " << record.client_request_id();
      }
      token = page.next_page_token();
    } while (!token.empty());
  }
  for (const auto& [client_id, feedback_id] : acknowledged) {
    auto it = stored.find(client_id);
    ASSERT_NE(it, stored.end()) << "acknowledged but lost: " << client_id;
    EXPECT_EQ(it->second, feedback_id);
  }
  // Stored but maybe never acknowledged (the kill came mid-answer): a client
  // retrying gets the original id, and nothing is stored twice.
  std::cout << acknowledged.size() << " acknowledged, " << stored.size()
            << " stored before kill -9\n";
}

TEST_F(EndToEndTest, DownstreamFailuresAreUnavailableAndRetrainingCatchesUp) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "resilient");
  ASSERT_TRUE(WaitForModel(*clients.personalization, "resilient", 1).ok());

  // concept-scoring down: a Predict needing new scores is UNAVAILABLE, and
  // feedback is still accepted.
  ASSERT_EQ(stack->Stop(Service::kScoring), 0);
  {
    v1::PredictRequest request;
    request.set_user_id("resilient");
    *request.mutable_task() =
        SmallTask("resilient", 99, v1::ADAPTATION_DO_NOW).task();
    request.mutable_task()->set_action("a task never seen before");
    grpc::ClientContext context;
    context.set_deadline(In(20));
    v1::PredictResponse response;
    const grpc::Status status =
        clients.personalization->Predict(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_THAT(status.error_message(), HasSubstr("concept-scoring"));
  }
  v1::SubmitFeedbackResponse submitted;
  ASSERT_TRUE(Submit(*clients.feedback,
                     SmallTask("resilient", 1, v1::ADAPTATION_DO_NOW),
                     &submitted)
                  .ok());
  // personalization down too: feedback is still acknowledged.
  ASSERT_EQ(stack->Stop(Service::kPersonalization), 0);
  ASSERT_TRUE(Submit(*clients.feedback,
                     SmallTask("resilient", 2, v1::ADAPTATION_DO_NOW),
                     &submitted)
                  .ok());
  absl::SleepFor(absl::Seconds(1));  // retrain attempts fail meanwhile
  ASSERT_TRUE(stack->Restart(Service::kScoring).ok());
  ASSERT_TRUE(stack->Restart(Service::kPersonalization).ok());
  // Nobody submits anything now: the outbox alone brings the model up to date.
  absl::StatusOr<v1::ModelInfo> info = WaitForModel(
      *clients.personalization, "resilient", 3, /*timeout_seconds=*/90);
  ASSERT_TRUE(info.ok()) << info.status();
}

TEST_F(EndToEndTest, ManyUsersAtOnceNeverSeeEachOthersModels) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  constexpr int kUsers = 6;
  constexpr int kTasks = 10;
  auto wanted = [](int u) {
    return u % 2 == 0 ? v1::ADAPTATION_DO_NOW : v1::ADAPTATION_NO_ACTION;
  };
  std::vector<std::thread> threads;
  for (int u = 0; u < kUsers; ++u) {
    threads.emplace_back([&, u] {
      const std::string user = absl::StrCat("user-", u);
      GiveSmallVocabulary(*clients.feedback, user);
      for (int i = 0; i < kTasks; ++i) {
        v1::SubmitFeedbackRequest request = SmallTask(user, i, wanted(u));
        request.mutable_preferences(0)->clear_explanations();
        v1::ConceptDefinition* mine = request.add_new_concepts();
        mine->set_component_type(v1::COMPONENT_TYPE_ACTION);
        mine->set_concept_text(absl::StrCat("matters to user ", u));
        v1::SubmitFeedbackResponse response;
        EXPECT_TRUE(Submit(*clients.feedback, request, &response).ok());
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  threads.clear();
  for (int u = 0; u < kUsers; ++u) {
    absl::StatusOr<v1::ModelInfo> info = WaitForModel(
        *clients.personalization, absl::StrCat("user-", u), kTasks + 1);
    ASSERT_TRUE(info.ok()) << info.status();
    // The user's own concept, and nobody else's.
    for (int other = 0; other < kUsers; ++other) {
      const bool has = std::count(info->vocabulary().action_concepts().begin(),
                                  info->vocabulary().action_concepts().end(),
                                  absl::StrCat("matters to user ", other)) > 0;
      EXPECT_EQ(has, other == u)
          << "user " << u << " vocabulary vs user " << other;
    }
  }
  // Concurrent Predicts for everyone, while more feedback arrives.
  std::atomic<int> right{0}, total{0};
  for (int u = 0; u < kUsers; ++u) {
    threads.emplace_back([&, u] {
      for (int i = 0; i < 20; ++i) {
        v1::PredictRequest request;
        request.set_user_id(absl::StrCat("user-", u));
        *request.mutable_task() = SmallTask("x", i % kTasks, wanted(u)).task();
        v1::StateVariable* asleep = request.mutable_state()->add_variables();
        asleep->set_name("weekend");
        asleep->set_value(i % 2 == 0);
        grpc::ClientContext context;
        context.set_deadline(In(20));
        v1::PredictResponse response;
        const grpc::Status status =
            clients.personalization->Predict(&context, request, &response);
        ASSERT_TRUE(status.ok()) << status.error_message();
        total.fetch_add(1);
        right.fetch_add(response.adaptation() == wanted(u) ? 1 : 0);
      }
    });
    threads.emplace_back([&, u] {
      v1::SubmitFeedbackResponse response;
      EXPECT_TRUE(Submit(*clients.feedback,
                         SmallTask(absl::StrCat("user-", u), 50, wanted(u)),
                         &response)
                      .ok());
    });
  }
  for (std::thread& thread : threads) thread.join();
  // Each user's model answers with that user's own preference.
  EXPECT_GE(right.load(), total.load() * 9 / 10)
      << right.load() << "/" << total.load();
}

// A fake LLM that rates every pair 6 (on the 1-10 scale), taking `delay`
// for components named "slow object ...".
std::unique_ptr<testing::FakeLlmServer> SlowForSlowObjects(
    absl::Duration delay) {
  auto llm = std::make_unique<testing::FakeLlmServer>(
      [delay](const std::string&, const nlohmann::json& body) {
        testing::FakeReply reply = testing::FakeReply::Chat("6");
        if (absl::StrContains(body.dump(), "slow object")) reply.delay = delay;
        return reply;
      });
  return llm->Start().ok() ? std::move(llm) : nullptr;
}

// The three services, concept-scoring asking `llm` on a miss, and `user`
// given the small vocabulary and a first model.
std::unique_ptr<TaacoStack> StartWithLlm(
    const testing::FakeLlmServer& llm, const std::string& user,
    std::vector<std::string> personalization_flags = {}) {
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  options.scoring_flags = {absl::StrCat("--llm_base_url=", llm.base_url()),
                           "--llm_model=fake-model"};
  options.personalization_flags = std::move(personalization_flags);
  options.feedback_flags = {"--retrain_quiet_ms=200"};
  absl::StatusOr<std::unique_ptr<TaacoStack>> stack =
      TaacoStack::Start(options);
  EXPECT_TRUE(stack.ok()) << stack.status();
  if (!stack.ok()) return nullptr;
  Clients clients(**stack);
  GiveSmallVocabulary(*clients.feedback, user);
  absl::StatusOr<v1::ModelInfo> model =
      WaitForModel(*clients.personalization, user, 1);
  EXPECT_TRUE(model.ok()) << model.status();
  return model.ok() ? std::move(*stack) : nullptr;
}

// A Predict whose scores must come from the LLM waits seconds; the warm
// Predicts of other robots must not wait behind it. More slow Predicts
// than gRPC has callback threads (at most 16) are in flight at once.
TEST_F(EndToEndTest, PredictsWaitingForTheLlmDoNotHoldUpWarmOnes) {
  constexpr int kSlow = 20;
  const absl::Duration llm_delay = absl::Seconds(2);
  std::unique_ptr<testing::FakeLlmServer> llm = SlowForSlowObjects(llm_delay);
  ASSERT_NE(llm, nullptr);
  std::unique_ptr<TaacoStack> stack = StartWithLlm(*llm, "patient");
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);

  v1::PredictRequest warm;
  warm.set_user_id("patient");
  *warm.mutable_task() = SmallTask("patient", 0, v1::ADAPTATION_DO_NOW).task();
  auto predict_warm = [&](int deadline_ms) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::milliseconds(deadline_ms));
    v1::PredictResponse response;
    return clients.personalization->Predict(&context, warm, &response);
  };
  ASSERT_TRUE(predict_warm(20000).ok());  // its scores are now local

  struct Slow {
    grpc::ClientContext context;
    v1::PredictResponse response;
    grpc::Status status;
    std::unique_ptr<grpc::ClientAsyncResponseReader<v1::PredictResponse>>
        reader;
  };
  grpc::CompletionQueue queue;
  std::vector<std::unique_ptr<Slow>> slow(kSlow);
  int outstanding = 0;
  // Whatever fails below, no call outlives its queue.
  absl::Cleanup drain = [&] {
    for (auto& call : slow) {
      if (call != nullptr) call->context.TryCancel();
    }
    void* tag;
    bool ok;
    while (outstanding > 0 && queue.Next(&tag, &ok)) --outstanding;
  };
  const absl::Time slow_start = absl::Now();
  for (int i = 0; i < kSlow; ++i) {
    slow[i] = std::make_unique<Slow>();
    v1::PredictRequest request = warm;
    request.mutable_task()->set_objects(0, absl::StrCat("slow object ", i));
    slow[i]->context.set_deadline(In(120));
    slow[i]->reader = clients.personalization->AsyncPredict(&slow[i]->context,
                                                            request, &queue);
    slow[i]->reader->Finish(&slow[i]->response, &slow[i]->status,
                            slow[i].get());
    ++outstanding;
  }
  absl::SleepFor(absl::Milliseconds(300));  // the slow ones are waiting now

  // Twenty warm Predicts, each answered well within the LLM's delay.
  const absl::Time warm_start = absl::Now();
  for (int i = 0; i < 20; ++i) {
    const grpc::Status status = predict_warm(1000);
    ASSERT_TRUE(status.ok()) << i << ": " << status.error_message();
  }
  EXPECT_LT(absl::Now() - warm_start, llm_delay);
  EXPECT_LT(absl::Now() - slow_start, llm_delay)
      << "the warm Predicts finished only after the LLM answered";

  // And every slow one is answered, from the LLM's ratings.
  for (int i = 0; i < kSlow; ++i) {
    void* tag;
    bool ok;
    ASSERT_TRUE(queue.Next(&tag, &ok));
    --outstanding;
    const Slow& done = *static_cast<Slow*>(tag);
    ASSERT_TRUE(done.status.ok()) << done.status.error_message();
    EXPECT_FALSE(done.response.used_estimated_scores());
    EXPECT_EQ(done.response.probabilities_size(), 4);
  }
  EXPECT_GE(llm->requests(), kSlow);
}

// Cold Predicts whose robots gave up while they waited for a pool thread
// cost no LLM calls.
TEST_F(EndToEndTest, AbandonedColdPredictsAskTheLlmNothing) {
  constexpr int kSlow = 20;
  std::unique_ptr<testing::FakeLlmServer> llm =
      SlowForSlowObjects(absl::Seconds(2));
  ASSERT_NE(llm, nullptr);
  std::unique_ptr<TaacoStack> stack =
      StartWithLlm(*llm, "hasty", {"--cold_predict_threads=2"});
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  const int64_t before = llm->requests();

  // Each gives up after 500 ms; only the first two reach a pool thread
  // before that, each asking the LLM once per object concept (2).
  std::vector<std::thread> robots;
  std::atomic<int> expired{0};
  for (int i = 0; i < kSlow; ++i) {
    robots.emplace_back([&, i] {
      v1::PredictRequest request;
      request.set_user_id("hasty");
      *request.mutable_task() =
          SmallTask("hasty", 0, v1::ADAPTATION_DO_NOW).task();
      request.mutable_task()->set_objects(0, absl::StrCat("slow object ", i));
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() +
                           std::chrono::milliseconds(500));
      v1::PredictResponse response;
      if (clients.personalization->Predict(&context, request, &response)
              .error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
        ++expired;
      }
    });
  }
  for (std::thread& robot : robots) robot.join();
  EXPECT_EQ(expired.load(), kSlow);
  absl::SleepFor(absl::Seconds(5));  // the first ones finish; the rest skip
  EXPECT_LE(llm->requests() - before, 2 * 2 * 2)
      << "abandoned Predicts still asked the LLM";
}

TEST_F(EndToEndTest, PredictWithoutModelOrWithUnknownStateIsRefusedClearly) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  v1::PredictRequest request;
  request.set_user_id("nobody");
  *request.mutable_task() =
      SmallTask("nobody", 1, v1::ADAPTATION_DO_NOW).task();
  {
    grpc::ClientContext context;
    v1::PredictResponse response;
    const grpc::Status status =
        clients.personalization->Predict(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(status.error_message(), HasSubstr("no trained model"));
  }
  GiveSmallVocabulary(*clients.feedback, "somebody");
  ASSERT_TRUE(WaitForModel(*clients.personalization, "somebody", 1).ok());
  request.set_user_id("somebody");
  v1::StateVariable* variable = request.mutable_state()->add_variables();
  variable->set_name("user is on the moon");
  {
    grpc::ClientContext context;
    v1::PredictResponse response;
    const grpc::Status status =
        clients.personalization->Predict(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(status.error_message(), HasSubstr("state.variables[0].name"));
  }
  request.mutable_state()->clear_variables();
  request.mutable_task()->clear_objects();
  {
    grpc::ClientContext context;
    v1::PredictResponse response;
    const grpc::Status status =
        clients.personalization->Predict(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(status.error_message(), HasSubstr("task.objects"));
  }
  // Deleting the user removes feedback, vocabulary and model.
  grpc::ClientContext context;
  v1::DeleteUserRequest delete_request;
  delete_request.set_user_id("somebody");
  v1::DeleteUserResponse deleted;
  ASSERT_TRUE(
      clients.feedback->DeleteUser(&context, delete_request, &deleted).ok());
  EXPECT_EQ(deleted.feedback_deleted(), 1);
  EXPECT_TRUE(deleted.model_deleted());
  *request.mutable_task() =
      SmallTask("somebody", 1, v1::ADAPTATION_DO_NOW).task();
  grpc::ClientContext predict_context;
  v1::PredictResponse response;
  EXPECT_EQ(
      clients.personalization->Predict(&predict_context, request, &response)
          .error_code(),
      grpc::StatusCode::FAILED_PRECONDITION);
}

// The conservative rule on the wire: a floor just above the model's
// confidence in its DO_NOW or DO_LATER answer turns it into REMIND (and
// says so), one just below leaves it; the probabilities are the model's
// either way; a floor outside [0, 1] is refused by name.
TEST_F(EndToEndTest, TheConfidenceFloorTurnsUnsureActionsIntoReminders) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "floored");
  ASSERT_TRUE(WaitForModel(*clients.personalization, "floored", 1).ok());
  auto predict = [&](double floor, v1::PredictResponse* response) {
    v1::PredictRequest request;
    request.set_user_id("floored");
    *request.mutable_task() =
        SmallTask("floored", 1, v1::ADAPTATION_DO_NOW).task();
    request.set_confidence_floor(floor);
    grpc::ClientContext context;
    return clients.personalization->Predict(&context, request, response);
  };
  v1::PredictResponse plain;
  ASSERT_TRUE(predict(0, &plain).ok());
  EXPECT_FALSE(plain.conservative());
  double confidence = 0;
  for (const v1::AdaptationProbability& p : plain.probabilities()) {
    if (p.adaptation() == plain.adaptation()) confidence = p.probability();
  }
  ASSERT_TRUE(plain.adaptation() == v1::ADAPTATION_DO_NOW ||
              plain.adaptation() == v1::ADAPTATION_DO_LATER)
      << "the small user's model should act on its own task";
  ASSERT_LT(confidence, 1.0);

  v1::PredictResponse unsure;
  ASSERT_TRUE(predict(std::nextafter(confidence, 2.0), &unsure).ok());
  EXPECT_EQ(unsure.adaptation(), v1::ADAPTATION_REMIND);
  EXPECT_TRUE(unsure.conservative());
  ASSERT_EQ(unsure.probabilities_size(), plain.probabilities_size());
  for (int c = 0; c < plain.probabilities_size(); ++c) {
    EXPECT_EQ(unsure.probabilities(c).probability(),
              plain.probabilities(c).probability());
  }
  v1::PredictResponse confident;
  ASSERT_TRUE(predict(confidence, &confident).ok());
  EXPECT_EQ(confident.adaptation(), plain.adaptation());
  EXPECT_FALSE(confident.conservative());

  for (double bad : {-0.1, 1.5, std::nan("")}) {
    v1::PredictResponse response;
    const grpc::Status status = predict(bad, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_THAT(status.error_message(), HasSubstr("confidence_floor"));
  }
}

// Runs taaco-grpc-call (schema from reflection only) and returns its stdout.
std::string RunReflectionClient(const std::string& args, int* exit_code) {
  const std::string command = absl::StrCat(std::getenv("TAACO_BIN_DIR"),
                                           "/taaco-grpc-call ", args, " 2>&1");
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe))
    output.append(buffer, n);
  *exit_code = WEXITSTATUS(pclose(pipe));
  return output;
}

// The tool's TLS and token flags for a caller holding `token` (no client
// certificate: robots and caregiver apps need none).
std::string ToolFlags(const TaacoStack& stack, const std::string& token) {
  return absl::StrCat("--tls_ca=", stack.ca_file(), " --token=", token, " ");
}

TEST_F(EndToEndTest, AReflectionOnlyClientCanSubmitFeedbackAndPredict) {
  std::unique_ptr<TaacoStack> stack = StartStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "json-user");
  const std::string robot =
      ToolFlags(*stack, StackToken(*stack, "robot", {"json-user"}));
  const std::string caregiver =
      ToolFlags(*stack, StackToken(*stack, "caregiver", {"json-user"}));
  int code = 0;
  const std::string listed = RunReflectionClient(
      robot + stack->address(Service::kPersonalization) + " list", &code);
  ASSERT_EQ(code, 0) << listed;
  EXPECT_THAT(listed, HasSubstr("taaco.v1.Personalization"));
  EXPECT_THAT(listed, HasSubstr("grpc.health.v1.Health"));

  const std::string submit =
      R"('{"userId": "json-user", "clientRequestId": "json-1",
      "task": {"action": "sharpening the knife", "activity": "tidying up",
               "objects": ["knife"], "locations": ["kitchen"]},
      "preferences": [{"adaptation": "ADAPTATION_NO_ACTION", "explanations": [
          {"componentType": "COMPONENT_TYPE_OBJECT", "component": "knife",
           "conceptText": "is sharp"}]}]}')";
  const std::string submitted = RunReflectionClient(
      caregiver + stack->address(Service::kFeedback) +
          " taaco.v1.FeedbackIngest/SubmitFeedback " + submit,
      &code);
  ASSERT_EQ(code, 0) << submitted;
  const nlohmann::json ack = nlohmann::json::parse(submitted);
  EXPECT_TRUE(absl::StartsWith(ack.value("feedbackId", ""), "fb_"))
      << submitted;

  ASSERT_TRUE(WaitForModel(*clients.personalization, "json-user", 2).ok());
  const std::string predict = R"('{"userId": "json-user", "numExplanations": 2,
      "task": {"action": "sharpening the knife", "activity": "tidying up",
               "objects": ["knife"], "locations": ["kitchen"]},
      "state": {"variables": [{"name": "weekend", "value": true}]}}')";
  const std::string predicted =
      RunReflectionClient(robot + stack->address(Service::kPersonalization) +
                              " taaco.v1.Personalization/Predict " + predict,
                          &code);
  ASSERT_EQ(code, 0) << predicted;
  const nlohmann::json answer = nlohmann::json::parse(predicted);
  EXPECT_TRUE(answer.contains("adaptation")) << predicted;
  EXPECT_EQ(answer["probabilities"].size(), 4u);
  EXPECT_EQ(answer["explanations"].size(), 2u);
  EXPECT_FALSE(answer["explanations"][0].value("sentence", "").empty());

  // Errors come back as the gRPC status, readable: a refusal for another
  // user, a bad field for an operator.
  const std::string refused = RunReflectionClient(
      robot + stack->address(Service::kPersonalization) +
          R"( taaco.v1.Personalization/Predict '{"userId": "someone-else"}')",
      &code);
  EXPECT_NE(code, 0);
  EXPECT_THAT(refused, HasSubstr("PERMISSION_DENIED"));
  const std::string bad = RunReflectionClient(
      ToolFlags(*stack, StackToken(*stack, "operator")) +
          stack->address(Service::kPersonalization) +
          R"( taaco.v1.Personalization/Predict '{"userId": ""}')",
      &code);
  EXPECT_NE(code, 0);
  EXPECT_THAT(bad, HasSubstr("user_id"));
}

}  // namespace
}  // namespace taaco
