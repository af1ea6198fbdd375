// Prometheus metrics of the three real binaries, scraped over HTTP the way
// Prometheus does: per-RPC counts by status code, and the domain metrics
// the README lists, after a known sequence of calls.
#include <atomic>
#include <map>
#include <sstream>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/testing/fake_llm_server.h"
#include "common/testing/service_process.h"
#include "common/testing/taaco_stack.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::TaacoStack;

using ::taaco::testing::Scrape;
using ::taaco::testing::Value;

TEST(MetricsTest, EachServiceCountsItsCallsAndWhatTheyDid) {
  // The LLM fails the first rating request (a retry), then rates 6.
  std::atomic<int> requests{0};
  testing::FakeLlmServer llm([&](const std::string&, const nlohmann::json&) {
    return requests++ == 0 ? testing::FakeReply::Status(500, "try again")
                           : testing::FakeReply::Chat("6");
  });
  ASSERT_TRUE(llm.Start().ok());
  const int scoring_port = testing::ServiceProcess::ReserveFreePort();
  const int personalization_port = testing::ServiceProcess::ReserveFreePort();
  const int feedback_port = testing::ServiceProcess::ReserveFreePort();
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  options.scoring_flags = {
      absl::StrCat("--llm_base_url=", llm.base_url()), "--llm_model=fake",
      absl::StrCat("--metrics_listen=127.0.0.1:", scoring_port)};
  options.personalization_flags = {
      "--config_overrides=max_epochs=20",
      absl::StrCat("--metrics_listen=127.0.0.1:", personalization_port)};
  options.feedback_flags = {
      "--retrain_quiet_ms=200",
      absl::StrCat("--metrics_listen=127.0.0.1:", feedback_port)};
  absl::StatusOr<std::unique_ptr<TaacoStack>> stack =
      TaacoStack::Start(options);
  ASSERT_TRUE(stack.ok()) << stack.status();
  Clients clients(**stack);

  // One imported task, two submissions, one repeat, one invalid.
  const std::string user = "metrics-user";
  testing::GiveSmallVocabulary(*clients.feedback, user);
  v1::SubmitFeedbackResponse submitted;
  for (int i = 1; i <= 2; ++i) {
    ASSERT_TRUE(
        testing::Submit(*clients.feedback,
                        testing::SmallTask(user, i, v1::ADAPTATION_REMIND),
                        &submitted)
            .ok());
  }
  ASSERT_TRUE(
      testing::Submit(*clients.feedback,
                      testing::SmallTask(user, 2, v1::ADAPTATION_REMIND),
                      &submitted)
          .ok());
  ASSERT_TRUE(submitted.duplicate());
  v1::SubmitFeedbackRequest invalid =
      testing::SmallTask(user, 3, v1::ADAPTATION_REMIND);
  invalid.clear_preferences();
  EXPECT_EQ(
      testing::Submit(*clients.feedback, invalid, &submitted).error_code(),
      grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_TRUE(testing::WaitForModel(*clients.personalization, user, 3).ok());
  v1::PredictResponse answer;
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(testing::Predict(*clients.personalization,
                                 testing::SmallPredict(user), &answer)
                    .ok());
  }

  const std::map<std::string, double> feedback = Scrape(feedback_port);
  EXPECT_EQ(Value(feedback, "taaco_feedback_acknowledged_total"), 3);
  EXPECT_EQ(Value(feedback, "taaco_feedback_duplicates_total"), 1);
  EXPECT_EQ(
      Value(feedback,
            "taaco_rpc_requests_total{code=\"OK\",method=\"SubmitFeedback\","
            "server=\"feedback-ingest\"}"),
      3);
  EXPECT_EQ(Value(feedback,
                  "taaco_rpc_requests_total{code=\"INVALID_ARGUMENT\",method="
                  "\"SubmitFeedback\",server=\"feedback-ingest\"}"),
            1);
  EXPECT_GE(Value(feedback, "taaco_outbox_pending"), 0);
  EXPECT_EQ(Value(feedback,
                  "taaco_rpc_latency_seconds_count{method=\"SubmitFeedback\","
                  "server=\"feedback-ingest\"}"),
            4);

  const std::map<std::string, double> personalization =
      Scrape(personalization_port);
  EXPECT_EQ(Value(personalization, "taaco_predict_latency_seconds_count"), 2);
  EXPECT_GT(Value(personalization, "taaco_predict_latency_seconds_sum"), 0);
  EXPECT_EQ(Value(personalization,
                  "taaco_rpc_requests_total{code=\"OK\",method=\"Predict\","
                  "server=\"personalization\"}"),
            2);
  EXPECT_GE(Value(personalization, "taaco_resident_models"), 1);
  EXPECT_EQ(Value(personalization, "taaco_prior_version"), 0);
  double trainings = 0;
  for (const char* result : {"full", "warm"}) {
    const std::string key = absl::StrCat(
        "taaco_trainings_total{model=\"user\",result=\"", result, "\"}");
    if (personalization.count(key)) trainings += personalization.at(key);
  }
  EXPECT_GE(trainings, 1);
  EXPECT_EQ(
      Value(personalization, "taaco_training_seconds_count{model=\"user\"}"),
      trainings);

  const std::map<std::string, double> scoring = Scrape(scoring_port);
  EXPECT_GT(Value(scoring, "taaco_score_cache_misses_total"), 0);
  EXPECT_GE(Value(scoring, "taaco_score_cache_hits_total"), 0);
  EXPECT_GT(Value(scoring, "taaco_llm_requests_total{outcome=\"success\"}"), 0);
  EXPECT_EQ(Value(scoring, "taaco_llm_requests_total{outcome=\"retry\"}"), 1);
  EXPECT_EQ(Value(scoring, "taaco_llm_requests_total{outcome=\"failure\"}"), 0);
  // No label anywhere names a user.
  for (const auto* samples : {&feedback, &personalization, &scoring}) {
    for (const auto& [key, unused_value] : *samples) {
      EXPECT_FALSE(absl::StrContains(key, user)) << key;
    }
  }
}

TEST(MetricsTest, AnAddressThatCannotBeBoundStopsTheService) {
  const int port = testing::ServiceProcess::ReserveFreePort();
  auto first = testing::ServiceProcess::Start(
      "taaco-concept-scoring",
      {absl::StrCat("--metrics_listen=127.0.0.1:", port)});
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = testing::ServiceProcess::Start(
      "taaco-concept-scoring",
      {absl::StrCat("--metrics_listen=127.0.0.1:", port)});
  EXPECT_FALSE(second.ok());
}

}  // namespace
}  // namespace taaco
