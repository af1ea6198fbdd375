// Many threads on the same users and pairs at once, in one process so that
// ThreadSanitizer sees every thread of the three services: Predict, Train,
// DeleteModel and DeleteUser interleaved; Score against ImportScores; a
// service host shutting down while its health flaps under load. Run by
// scripts/test --sanitize=thread (and in every other build).
#include <atomic>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "gtest/gtest.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"
#include "tests/stack/in_process_services.h"

namespace taaco {
namespace {

using ::taaco::testing::InProcessServices;

std::chrono::system_clock::time_point In(int seconds) {
  return std::chrono::system_clock::now() + std::chrono::seconds(seconds);
}

v1::SubmitFeedbackRequest Feedback(const std::string& user, int index) {
  v1::SubmitFeedbackRequest request;
  request.set_user_id(user);
  request.set_client_request_id(absl::StrCat(user, "-", index));
  request.mutable_task()->set_action(absl::StrCat("handling thing ", index));
  request.mutable_task()->set_activity("tidying up");
  request.mutable_task()->add_objects(index % 2 ? "knife" : "glass");
  request.mutable_task()->add_locations("kitchen");
  request.add_preferences()->set_adaptation(index % 2 ? v1::ADAPTATION_REMIND
                                                      : v1::ADAPTATION_DO_NOW);
  return request;
}

void RunFor(absl::Duration duration, int threads,
            const std::function<void(int thread, std::mt19937_64& rng)>& step) {
  const absl::Time end = absl::Now() + duration;
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      std::mt19937_64 rng(t);
      while (absl::Now() < end) step(t, rng);
    });
  }
  for (std::thread& worker : workers) worker.join();
}

TEST(ConcurrencyStressTest, PredictTrainAndDeletionsOnTheSameUsers) {
  InProcessServices services;
  const std::vector<std::string> users = {"a", "b", "c"};
  std::atomic<int> answered{0};
  RunFor(absl::Seconds(6), 6, [&](int, std::mt19937_64& rng) {
    const std::string& user = users[rng() % users.size()];
    grpc::ClientContext context;
    context.set_deadline(In(30));
    switch (rng() % 6) {
      case 0: {
        v1::SubmitFeedbackResponse response;
        const grpc::Status status = services.feedback().SubmitFeedback(
            &context, Feedback(user, static_cast<int>(rng() % 4)), &response);
        EXPECT_TRUE(status.ok()) << status.error_message();
        break;
      }
      case 1: {
        v1::TrainRequest request;
        request.set_user_id(user);
        request.set_wait(rng() % 2 == 0);
        v1::TrainResponse response;
        const grpc::Status status =
            services.personalization().Train(&context, request, &response);
        // A deletion overtaking the training aborts it.
        EXPECT_TRUE(status.ok() ||
                    status.error_code() == grpc::StatusCode::ABORTED)
            << status.error_message();
        break;
      }
      case 2: {
        v1::DeleteModelRequest request;
        request.set_user_id(user);
        v1::DeleteModelResponse response;
        const grpc::Status status = services.personalization().DeleteModel(
            &context, request, &response);
        EXPECT_TRUE(status.ok()) << status.error_message();
        break;
      }
      case 3: {
        v1::DeleteUserRequest request;
        request.set_user_id(user);
        v1::DeleteUserResponse response;
        EXPECT_TRUE(
            services.feedback().DeleteUser(&context, request, &response).ok());
        break;
      }
      default: {
        v1::PredictRequest request;
        request.set_user_id(user);
        request.mutable_task()->set_action("handling thing 1");
        request.mutable_task()->set_activity("tidying up");
        request.mutable_task()->add_objects("knife");
        request.mutable_task()->add_locations("kitchen");
        v1::PredictResponse response;
        const grpc::Status status =
            services.personalization().Predict(&context, request, &response);
        EXPECT_TRUE(status.ok() || status.error_code() ==
                                       grpc::StatusCode::FAILED_PRECONDITION)
            << status.error_message();
        if (status.ok()) ++answered;
      }
    }
  });
  std::cout << answered.load() << " predictions answered\n";
  // Once every user is deleted and nothing trains, no model answers.
  for (const std::string& user : users) {
    grpc::ClientContext context;
    v1::DeleteUserRequest request;
    request.set_user_id(user);
    v1::DeleteUserResponse response;
    ASSERT_TRUE(
        services.feedback().DeleteUser(&context, request, &response).ok());
  }
  for (const std::string& user : users) {
    bool training = true;
    while (training) {
      grpc::ClientContext context;
      v1::GetModelInfoRequest request;
      request.set_user_id(user);
      v1::ModelInfo info;
      ASSERT_TRUE(services.personalization()
                      .GetModelInfo(&context, request, &info)
                      .ok());
      training = info.training_in_progress();
      if (!training) {
        EXPECT_EQ(info.model_version(), 0) << user;
      }
      if (training) absl::SleepFor(absl::Milliseconds(50));
    }
  }
}

TEST(ConcurrencyStressTest, ScoreAgainstImportScores) {
  ConceptScoringOptions options;
  options.trusted_scorers = {"curated"};
  RunningService running(TempDbPath("stress"), options);
  RunFor(absl::Seconds(4), 6, [&](int thread, std::mt19937_64& rng) {
    const int item = static_cast<int>(rng() % 50);
    grpc::ClientContext context;
    context.set_deadline(In(30));
    if (thread % 3 == 0) {
      v1::ImportScoresRequest request;
      request.set_scorer("curated");
      v1::ScoreRecord* record = request.add_records();
      record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
      record->set_component(absl::StrCat("item ", item));
      record->set_concept_text("is sharp");
      record->set_rating(1 + item % 10);
      v1::ImportScoresResponse response;
      EXPECT_TRUE(
          running.stub().ImportScores(&context, request, &response).ok());
      return;
    }
    v1::ScoreResponse response;
    ASSERT_TRUE(running.stub()
                    .Score(&context,
                           OneQuery(v1::COMPONENT_TYPE_OBJECT,
                                    absl::StrCat("item ", item), "is sharp"),
                           &response)
                    .ok());
    const v1::ScoreResult& result = response.results(0);
    // Either imported (then with the rating imported) or estimated.
    if (result.source() == v1::SCORE_SOURCE_CACHE) {
      EXPECT_EQ(result.raw_rating(), 1 + item % 10);
    } else {
      EXPECT_EQ(result.source(), v1::SCORE_SOURCE_ESTIMATED);
    }
  });
}

TEST(ConcurrencyStressTest, ShutdownWhileHealthFlapsUnderLoad) {
  for (int round = 0; round < 3; ++round) {
    auto cache = ScoreCache::Open(TempDbPath(absl::StrCat("flap", round)));
    ASSERT_TRUE(cache.ok());
    ConceptScoringService service(ConceptScoringOptions(), *std::move(cache));
    ServiceHost host("concept-scoring");
    host.AddService(&service, "taaco.v1.ConceptScoring");
    ASSERT_TRUE(host.Start("127.0.0.1:0", "").ok());
    std::atomic<bool> stop{false};
    std::thread flapper([&] {
      bool serving = true;
      while (!stop.load()) {
        serving = !serving;
        host.SetServing(serving);
        host.SetStorageHealthy(serving);
      }
    });
    std::vector<std::thread> callers;
    for (int t = 0; t < 4; ++t) {
      callers.emplace_back([&, t] {
        auto stub = v1::ConceptScoring::NewStub(
            grpc::CreateChannel(absl::StrCat("127.0.0.1:", host.port()),
                                grpc::InsecureChannelCredentials()));
        for (int i = 0; !stop.load(); ++i) {
          grpc::ClientContext context;
          context.set_deadline(In(5));
          v1::ScoreResponse response;
          stub->Score(&context,
                      OneQuery(v1::COMPONENT_TYPE_OBJECT,
                               absl::StrCat("thing ", t, " ", i), "is fragile"),
                      &response);
        }
      });
    }
    absl::SleepFor(absl::Milliseconds(500));
    host.Shutdown(0.5);
    stop.store(true);
    flapper.join();
    for (std::thread& caller : callers) caller.join();
  }
}

}  // namespace
}  // namespace taaco
