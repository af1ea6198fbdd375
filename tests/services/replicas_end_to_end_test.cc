// The deployment on more than one process per service, on loopback: one
// throwaway PostgreSQL server holding feedback-ingest's and
// personalization's state, two feedback-ingest replicas, three
// personalization replicas and concept-scoring. A retrain on one
// personalization replica is served by all three within a second;
// feedback acknowledged by a replica that is then killed (SIGKILL) is
// there, and the retrain it left in the outbox is sent by the other; a
// killed personalization replica restarts and serves the newest version at
// once.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "common/testing/postgres_server.h"
#include "common/testing/service_process.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/services/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::ServiceProcess;

std::shared_ptr<grpc::Channel> ChannelTo(const ServiceProcess& process) {
  return grpc::CreateChannel(process.address(),
                             grpc::InsecureChannelCredentials());
}

std::unique_ptr<ServiceProcess> Start(
    const std::string& binary, std::vector<std::string> flags,
    const std::string& listen = "127.0.0.1:0") {
  absl::StatusOr<std::unique_ptr<ServiceProcess>> process =
      ServiceProcess::Start(binary, std::move(flags), listen);
  EXPECT_TRUE(process.ok()) << binary << ": " << process.status();
  return process.ok() ? std::move(*process) : nullptr;
}

int64_t ServedVersion(v1::Personalization::Stub& stub,
                      const std::string& user) {
  grpc::ClientContext context;
  context.set_deadline(testing::In(10));
  v1::GetModelInfoRequest request;
  request.set_user_id(user);
  v1::ModelInfo info;
  return stub.GetModelInfo(&context, request, &info).ok() ? info.model_version()
                                                          : -1;
}

TEST(ReplicasEndToEndTest,
     EveryReplicaServesTheNewestModelAndKillsLoseNothing) {
  absl::StatusOr<std::unique_ptr<testing::PostgresServer>> server =
      testing::PostgresServer::Start();
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::string> feedback_db =
      (*server)->CreateDatabase("feedback");
  absl::StatusOr<std::string> models_db = (*server)->CreateDatabase("models");
  ASSERT_TRUE(feedback_db.ok() && models_db.ok());

  std::unique_ptr<ServiceProcess> scoring = Start("taaco-concept-scoring", {});
  ASSERT_NE(scoring, nullptr);
  // Each service reaches every replica of the other through one channel
  // (round robin over the addresses that answer), as a headless Service's
  // name gives it in Kubernetes.
  std::vector<std::string> personalization_addresses, feedback_addresses;
  for (int i = 0; i < 3; ++i) {
    personalization_addresses.push_back(
        absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort()));
  }
  for (int i = 0; i < 2; ++i) {
    feedback_addresses.push_back(
        absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort()));
  }
  const std::vector<std::string> personalization_flags = {
      absl::StrCat("--db=", *models_db), "--scoring_addr=" + scoring->address(),
      "--feedback_addr=ipv4:" + absl::StrJoin(feedback_addresses, ","),
      "--config_overrides=max_epochs=30", "--prior_retrain_interval=0"};
  const std::vector<std::string> feedback_flags = {
      absl::StrCat("--db=", *feedback_db),
      "--personalization_addr=ipv4:" +
          absl::StrJoin(personalization_addresses, ","),
      "--retrain_quiet_ms=100"};
  std::vector<std::unique_ptr<ServiceProcess>> personalization;
  for (const std::string& address : personalization_addresses) {
    personalization.push_back(
        Start("taaco-personalization", personalization_flags, address));
  }
  std::unique_ptr<ServiceProcess> feedback_a =
      Start("taaco-feedback-ingest", feedback_flags, feedback_addresses[0]);
  std::unique_ptr<ServiceProcess> feedback_b =
      Start("taaco-feedback-ingest", feedback_flags, feedback_addresses[1]);
  for (const auto& p : personalization) ASSERT_NE(p, nullptr);
  ASSERT_NE(feedback_a, nullptr);
  ASSERT_NE(feedback_b, nullptr);
  auto via_a = v1::FeedbackIngest::NewStub(ChannelTo(*feedback_a));
  auto via_b = v1::FeedbackIngest::NewStub(ChannelTo(*feedback_b));
  std::vector<std::unique_ptr<v1::Personalization::Stub>> robots;
  for (const auto& p : personalization) {
    robots.push_back(v1::Personalization::NewStub(ChannelTo(*p)));
  }

  const std::string user = "replicated-user";
  testing::GiveSmallVocabulary(*via_b, user);
  std::vector<std::string> acknowledged;
  for (int i = 1; i <= 3; ++i) {
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(
        testing::Submit(i % 2 ? *via_a : *via_b,
                        testing::SmallTask(user, i, v1::ADAPTATION_REMIND),
                        &response)
            .ok());
    acknowledged.push_back(response.feedback_id());
  }
  // Trained by whichever replica the retrain reached; all serve it.
  absl::StatusOr<v1::ModelInfo> trained =
      testing::WaitForModel(*robots[0], user, 4);
  ASSERT_TRUE(trained.ok()) << trained.status();
  const absl::Time installed = absl::Now();
  // Every replica answers Predict with that version within a second.
  for (size_t r = 0; r < robots.size(); ++r) {
    while (ServedVersion(*robots[r], user) != trained->model_version() &&
           absl::Now() - installed < absl::Seconds(5)) {
      absl::SleepFor(absl::Milliseconds(10));
    }
    v1::PredictResponse answer;
    ASSERT_TRUE(
        testing::Predict(*robots[r], testing::SmallPredict(user), &answer).ok())
        << "replica " << r;
    EXPECT_EQ(answer.model_version(), trained->model_version()) << r;
  }
  const absl::Duration reach = absl::Now() - installed;
  std::cout << "version " << trained->model_version()
            << " served by all three replicas "
            << absl::ToDoubleMilliseconds(reach) << " ms after it was\n";
  EXPECT_LT(reach, absl::Seconds(1));

  // Feedback acknowledged by a replica killed right after is all there.
  for (int i = 4; i < 14; ++i) {
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(testing::Submit(
                    *via_a, testing::SmallTask(user, i, v1::ADAPTATION_DO_NOW),
                    &response)
                    .ok());
    acknowledged.push_back(response.feedback_id());
  }
  feedback_a->Kill();
  v1::ListFeedbackRequest list;
  list.set_user_id(user);
  list.set_page_size(1000);
  grpc::ClientContext context;
  context.set_deadline(testing::In(10));
  v1::ListFeedbackResponse listed;
  ASSERT_TRUE(via_b->ListFeedback(&context, list, &listed).ok());
  ASSERT_EQ(listed.feedback_size(), static_cast<int>(acknowledged.size()) + 1);
  for (size_t i = 0; i < acknowledged.size(); ++i) {
    EXPECT_EQ(listed.feedback(i + 1).feedback_id(), acknowledged[i]);
  }

  // The retrain those records queued, left in the outbox by the killed
  // replica, is sent by the other one (it rescans the outbox), and the new
  // version reaches the replicas that hold the old one in memory.
  absl::StatusOr<v1::ModelInfo> retrained = testing::WaitForModel(
      *robots[0], user, static_cast<int>(acknowledged.size()) + 1, 60);
  ASSERT_TRUE(retrained.ok()) << retrained.status();
  EXPECT_GT(retrained->model_version(), trained->model_version());
  const absl::Time retrained_at = absl::Now();
  while (ServedVersion(*robots[1], user) != retrained->model_version() &&
         absl::Now() - retrained_at < absl::Seconds(5)) {
    absl::SleepFor(absl::Milliseconds(10));
  }
  const absl::Duration newer_reach = absl::Now() - retrained_at;
  EXPECT_EQ(ServedVersion(*robots[1], user), retrained->model_version());
  std::cout << "version " << retrained->model_version()
            << " replaced the resident one on another replica after "
            << absl::ToDoubleMilliseconds(newer_reach) << " ms\n";
  EXPECT_LT(newer_reach, absl::Seconds(1));

  // A killed personalization replica restarts on the shared store and
  // answers with the newest version straight away.
  personalization[2]->Kill();
  personalization[2] = Start("taaco-personalization", personalization_flags,
                             personalization_addresses[2]);
  ASSERT_NE(personalization[2], nullptr);
  auto restarted = v1::Personalization::NewStub(ChannelTo(*personalization[2]));
  // A robot's client retries: the first call may meet the connection the
  // killed process left (gRPC shares connections to one address).
  v1::PredictResponse answer;
  grpc::Status after_restart;
  int attempts = 0;
  do {
    if (attempts > 0) absl::SleepFor(absl::Milliseconds(100));
    after_restart =
        testing::Predict(*restarted, testing::SmallPredict(user), &answer);
  } while (!after_restart.ok() && ++attempts < 5);
  ASSERT_TRUE(after_restart.ok()) << after_restart.error_message();
  std::cout << "the restarted replica answered after " << attempts
            << " client retries\n";
  EXPECT_EQ(answer.model_version(), ServedVersion(*robots[0], user));
}

}  // namespace
}  // namespace taaco
