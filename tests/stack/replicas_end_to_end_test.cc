// The deployment on more than one process per service, on loopback, with
// one throwaway PostgreSQL server holding the replicated services' state.
//
// EveryReplicaServesTheNewestModelAndKillsLoseNothing: two feedback-ingest
// replicas, three personalization replicas and concept-scoring. A retrain
// on one personalization replica is served by all three within a second;
// feedback acknowledged by a replica that is then killed (SIGKILL) is
// there, and the retrain it left in the outbox is sent by the other; a
// killed personalization replica restarts and serves the newest version at
// once; a retrain repeated on another replica trains nothing.
//
// KillsUnderLoadLoseNothingAndTrainEachGenerationOnce: two concept-scoring,
// three personalization and two feedback-ingest replicas under load
// (caregivers submitting through one feedback replica, robots predicting
// round robin over all personalization replicas), with one replica of each
// kind killed and started again mid-load.
#include <atomic>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "common/testing/postgres_server.h"
#include "common/testing/scratch_directory.h"
#include "common/testing/service_process.h"
#include "common/util/user_pseudonym.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::ServiceProcess;

std::shared_ptr<grpc::Channel> ChannelTo(const ServiceProcess& process) {
  return grpc::CreateChannel(process.address(),
                             grpc::InsecureChannelCredentials());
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

// Addresses reserved for `count` replicas.
std::vector<std::string> ReserveAddresses(int count) {
  std::vector<std::string> addresses;
  for (int i = 0; i < count; ++i) {
    addresses.push_back(
        absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort()));
  }
  return addresses;
}

TEST(ReplicasEndToEndTest,
     EveryReplicaServesTheNewestModelAndKillsLoseNothing) {
  absl::StatusOr<std::string> feedback_db =
      testing::NewDatabaseOnSharedServer();
  absl::StatusOr<std::string> models_db = testing::NewDatabaseOnSharedServer();
  ASSERT_TRUE(feedback_db.ok() && models_db.ok());

  std::unique_ptr<ServiceProcess> scoring =
      testing::StartService("taaco-concept-scoring", {});
  ASSERT_NE(scoring, nullptr);
  // Each service reaches every replica of the other through one channel
  // (round robin over the addresses that answer), as a headless Service's
  // name gives it in Kubernetes.
  const std::vector<std::string> personalization_addresses =
      ReserveAddresses(3);
  const std::vector<std::string> feedback_addresses = ReserveAddresses(2);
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
    personalization.push_back(testing::StartService(
        "taaco-personalization", personalization_flags, address));
  }
  std::unique_ptr<ServiceProcess> feedback_a = testing::StartService(
      "taaco-feedback-ingest", feedback_flags, feedback_addresses[0]);
  std::unique_ptr<ServiceProcess> feedback_b = testing::StartService(
      "taaco-feedback-ingest", feedback_flags, feedback_addresses[1]);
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

  // The same retrain asked of the other replicas (a repeated request) is
  // recognised from the stored model: nothing is trained again.
  for (size_t r = 1; r < robots.size(); ++r) {
    grpc::ClientContext context;
    context.set_deadline(testing::In(60));
    v1::TrainRequest request;
    request.set_user_id(user);
    request.set_wait(true);
    v1::TrainResponse response;
    ASSERT_TRUE(robots[r]->Train(&context, request, &response).ok()) << r;
    EXPECT_EQ(response.model_version(), trained->model_version()) << r;
  }
  EXPECT_EQ(ServedVersion(*robots[0], user), trained->model_version());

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
  absl::StatusOr<std::vector<v1::Feedback>> listed =
      testing::ListUserFeedback(*via_b, user);
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), acknowledged.size() + 1);
  for (size_t i = 0; i < acknowledged.size(); ++i) {
    EXPECT_EQ((*listed)[i + 1].feedback_id(), acknowledged[i]);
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
  personalization[2] =
      testing::StartService("taaco-personalization", personalization_flags,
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

// What a client does when a replica disappears under it: tries again,
// a few times, with a pause. Returns the last status and the retries used.
template <typename Call>
std::pair<grpc::Status, int> WithRetries(int attempts, Call call) {
  grpc::Status status;
  int retries = 0;
  for (int i = 0; i < attempts; ++i) {
    status = call();
    if (status.ok() ||
        (status.error_code() != grpc::StatusCode::UNAVAILABLE &&
         status.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED)) {
      break;
    }
    ++retries;
    absl::SleepFor(absl::Milliseconds(200));
  }
  return {status, retries};
}

// The "model_trained" lines of personalization logs: per user (as the logs
// name them: LoggedUserId), the feedback count of each version trained.
std::map<std::string, std::vector<std::pair<int64_t, int>>> TrainingsLogged(
    const std::vector<std::string>& log_files) {
  std::map<std::string, std::vector<std::pair<int64_t, int>>> trainings;
  for (const std::string& file : log_files) {
    std::ifstream in(file);
    std::string line;
    while (std::getline(in, line)) {
      const nlohmann::json entry = nlohmann::json::parse(line, nullptr, false);
      if (entry.is_discarded() || entry.value("event", "") != "model_trained") {
        continue;
      }
      trainings[entry.value("user", "")].emplace_back(
          std::stoll(entry.value("version", "0")),
          std::stoi(entry.value("feedback", "0")));
    }
  }
  return trainings;
}

TEST(ReplicasEndToEndTest,
     KillsUnderLoadLoseNothingAndTrainEachGenerationOnce) {
  absl::StatusOr<std::string> feedback_db =
      testing::NewDatabaseOnSharedServer();
  absl::StatusOr<std::string> models_db = testing::NewDatabaseOnSharedServer();
  absl::StatusOr<std::string> scores_db = testing::NewDatabaseOnSharedServer();
  ASSERT_TRUE(feedback_db.ok() && models_db.ok() && scores_db.ok());

  const std::vector<std::string> scoring_addresses = ReserveAddresses(2);
  const std::vector<std::string> personalization_addresses =
      ReserveAddresses(3);
  const std::vector<std::string> feedback_addresses = ReserveAddresses(2);
  const std::vector<std::string> scoring_flags = {
      absl::StrCat("--db=", *scores_db)};
  // One pseudonym key for the replicas (and this test), so that their logs
  // name a user alike.
  const testing::ScratchDirectory keys;
  const std::string pseudonym_key = "replica-log-pseudonym-key-0123456789";
  const std::string key_file = keys.File("pseudonym.key");
  std::ofstream(key_file) << pseudonym_key;
  ASSERT_TRUE(ConfigureLoggedUserIds(/*plain=*/false, pseudonym_key).ok());
  const std::vector<std::string> personalization_flags = {
      absl::StrCat("--db=", *models_db),
      "--scoring_addr=ipv4:" + absl::StrJoin(scoring_addresses, ","),
      "--feedback_addr=ipv4:" + absl::StrJoin(feedback_addresses, ","),
      "--config_overrides=max_epochs=30",
      "--prior_retrain_interval=0",
      "--log_pseudonym_key_file=" + key_file};
  const std::vector<std::string> feedback_flags = {
      absl::StrCat("--db=", *feedback_db),
      "--personalization_addr=ipv4:" +
          absl::StrJoin(personalization_addresses, ","),
      "--retrain_quiet_ms=100"};
  const testing::ScratchDirectory logs;
  std::vector<std::string> personalization_logs;
  for (int i = 0; i < 3; ++i) {
    personalization_logs.push_back(
        logs.File(absl::StrCat("personalization-", i, ".log")));
  }

  std::vector<std::unique_ptr<ServiceProcess>> scoring, personalization,
      feedback;
  for (const std::string& address : scoring_addresses) {
    scoring.push_back(
        testing::StartService("taaco-concept-scoring", scoring_flags, address));
    ASSERT_NE(scoring.back(), nullptr);
  }
  for (int i = 0; i < 3; ++i) {
    personalization.push_back(testing::StartService(
        "taaco-personalization", personalization_flags,
        personalization_addresses[i], personalization_logs[i]));
    ASSERT_NE(personalization.back(), nullptr);
  }
  for (const std::string& address : feedback_addresses) {
    feedback.push_back(testing::StartService("taaco-feedback-ingest",
                                             feedback_flags, address));
    ASSERT_NE(feedback.back(), nullptr);
  }
  // Caregivers' apps reach one feedback replica; robots all of
  // personalization's.
  auto caregivers = v1::FeedbackIngest::NewStub(ChannelTo(*feedback[0]));
  auto robots = v1::Personalization::NewStub(
      testing::RoundRobinChannel(personalization_addresses));

  const std::vector<std::string> users = {"household-1", "household-2",
                                          "household-3", "household-4"};
  absl::Mutex mutex;
  std::map<std::string, std::set<std::string>> acknowledged;
  auto submit = [&](const std::string& user, int index) {
    const v1::SubmitFeedbackRequest request = testing::SmallTask(
        user, index,
        index % 3 == 0 ? v1::ADAPTATION_DO_NOW : v1::ADAPTATION_REMIND);
    v1::SubmitFeedbackResponse response;
    // The same client_request_id on every attempt: a retry of a submission
    // that was stored before the answer got lost is stored once.
    const auto [status, retries] = WithRetries(60, [&] {
      grpc::ClientContext context;
      context.set_deadline(testing::In(3));
      return caregivers->SubmitFeedback(&context, request, &response);
    });
    if (!status.ok()) return status;
    absl::MutexLock lock(&mutex);
    acknowledged[user].insert(response.feedback_id());
    return status;
  };
  for (const std::string& user : users) {
    testing::GiveSmallVocabulary(*caregivers, user);
    for (int i = 1; i <= 3; ++i) ASSERT_TRUE(submit(user, i).ok());
  }
  for (const std::string& user : users) {
    ASSERT_TRUE(testing::WaitForModel(*robots, user, 4, 60).ok()) << user;
  }

  std::atomic<bool> stop{false};
  std::atomic<int> submissions{0}, submissions_failed{0};
  std::atomic<int> predicts{0}, predicts_retried{0}, predicts_failed{0};
  std::atomic<int> most_retries{0};
  std::vector<std::thread> load;
  for (int c = 0; c < 2; ++c) {
    load.emplace_back([&, c] {
      for (int i = 4; !stop.load(); ++i) {
        const std::string& user = users[(2 * c + i) % users.size()];
        if (submit(user, i * 2 + c).ok()) {
          ++submissions;
        } else {
          ++submissions_failed;
        }
        absl::SleepFor(absl::Milliseconds(40));
      }
    });
  }
  for (int r = 0; r < 2; ++r) {
    load.emplace_back([&, r] {
      for (int i = 0; !stop.load(); ++i) {
        const std::string& user = users[(i + r) % users.size()];
        v1::PredictResponse answer;
        const auto [status, retries] = WithRetries(5, [&] {
          return testing::Predict(*robots, testing::SmallPredict(user),
                                  &answer);
        });
        ++predicts;
        if (retries > 0) ++predicts_retried;
        if (!status.ok()) ++predicts_failed;
        int seen = most_retries.load();
        while (retries > seen &&
               !most_retries.compare_exchange_weak(seen, retries)) {
        }
        absl::SleepFor(absl::Milliseconds(5));
      }
    });
  }
  // One replica of each kind killed mid-load and started again a second
  // later on its address.
  absl::SleepFor(absl::Seconds(2));
  personalization[1]->Kill();
  absl::SleepFor(absl::Seconds(1));
  personalization[1] = testing::StartService(
      "taaco-personalization", personalization_flags,
      personalization_addresses[1], personalization_logs[1]);
  absl::SleepFor(absl::Seconds(1));
  scoring[0]->Kill();
  absl::SleepFor(absl::Seconds(1));
  scoring[0] = testing::StartService("taaco-concept-scoring", scoring_flags,
                                     scoring_addresses[0]);
  absl::SleepFor(absl::Seconds(1));
  feedback[0]->Kill();
  absl::SleepFor(absl::Seconds(1));
  feedback[0] = testing::StartService("taaco-feedback-ingest", feedback_flags,
                                      feedback_addresses[0]);
  absl::SleepFor(absl::Seconds(2));
  stop.store(true);
  for (std::thread& thread : load) thread.join();
  ASSERT_NE(personalization[1], nullptr);
  ASSERT_NE(scoring[0], nullptr);
  ASSERT_NE(feedback[0], nullptr);

  std::cout << submissions.load() << " submissions acknowledged under load ("
            << submissions_failed.load() << " not), " << predicts.load()
            << " predicts, " << predicts_retried.load()
            << " needed client retries (at most " << most_retries.load()
            << "), " << predicts_failed.load() << " failed after retries\n";
  EXPECT_EQ(submissions_failed.load(), 0);
  EXPECT_EQ(predicts_failed.load(), 0);
  EXPECT_GT(submissions.load(), 20);
  EXPECT_GT(predicts.load(), 100);

  // Every acknowledged submission is stored, once; the ImportPersona task
  // is the first record of each user.
  std::map<std::string, int> stored_count;
  for (const std::string& user : users) {
    absl::StatusOr<std::vector<v1::Feedback>> listed =
        testing::ListUserFeedback(*caregivers, user);
    ASSERT_TRUE(listed.ok()) << listed.status();
    std::set<std::string> ids, request_ids;
    for (const v1::Feedback& record : *listed) {
      ids.insert(record.feedback_id());
      request_ids.insert(record.client_request_id());
    }
    EXPECT_EQ(request_ids.size(), listed->size())
        << user << ": a submission stored twice";
    for (const std::string& id : acknowledged[user]) {
      EXPECT_TRUE(ids.contains(id)) << user << " lost " << id;
    }
    EXPECT_EQ(listed->size(), acknowledged[user].size() + 1) << user;
    stored_count[user] = static_cast<int>(listed->size());
  }

  // Every user's served model covers their latest feedback, on every
  // replica, once the retrains the load queued are through.
  std::vector<std::unique_ptr<v1::Personalization::Stub>> replicas;
  for (const auto& process : personalization) {
    replicas.push_back(v1::Personalization::NewStub(ChannelTo(*process)));
  }
  const absl::Time settle_deadline = absl::Now() + absl::Seconds(120);
  for (const std::string& user : users) {
    for (size_t r = 0; r < replicas.size(); ++r) {
      int covered = 0;
      while (absl::Now() < settle_deadline) {
        grpc::ClientContext context;
        context.set_deadline(testing::In(10));
        v1::GetModelInfoRequest request;
        request.set_user_id(user);
        v1::ModelInfo info;
        if (replicas[r]->GetModelInfo(&context, request, &info).ok()) {
          covered = info.feedback_count();
        }
        if (covered == stored_count[user]) break;
        absl::SleepFor(absl::Milliseconds(100));
      }
      EXPECT_EQ(covered, stored_count[user]) << user << " on replica " << r;
    }
  }

  // A new version reaches every replica (the restarted one included)
  // within a second.
  ASSERT_TRUE(submit(users[0], 100000).ok());
  absl::StatusOr<v1::ModelInfo> newest = testing::WaitForModel(
      *replicas[0], users[0], stored_count[users[0]] + 1, 60);
  ASSERT_TRUE(newest.ok()) << newest.status();
  const absl::Time installed = absl::Now();
  for (auto& replica : replicas) {
    while (ServedVersion(*replica, users[0]) != newest->model_version() &&
           absl::Now() - installed < absl::Seconds(5)) {
      absl::SleepFor(absl::Milliseconds(10));
    }
  }
  const absl::Duration reach = absl::Now() - installed;
  std::cout << "after the kills, version " << newest->model_version()
            << " was served by all three replicas "
            << absl::ToDoubleMilliseconds(reach) << " ms after it was\n";
  EXPECT_LT(reach, absl::Seconds(1));

  // Each generation was trained once: no two versions of a user were
  // trained from the same feedback (it only grows here), whichever replica
  // trained them, killed ones included.
  const auto trainings = TrainingsLogged(personalization_logs);
  int total = 0;
  for (const std::string& user : users) {
    const std::string logged = LoggedUserId(user);
    EXPECT_NE(logged, user);
    ASSERT_TRUE(trainings.contains(logged)) << user;
    std::set<int64_t> versions;
    std::set<int> feedback_counts;
    for (const auto& [version, feedback_count] : trainings.at(logged)) {
      EXPECT_TRUE(versions.insert(version).second)
          << user << ": version " << version << " trained twice";
      EXPECT_TRUE(feedback_counts.insert(feedback_count).second)
          << user << ": " << feedback_count
          << " records trained into two versions";
    }
    total += static_cast<int>(trainings.at(logged).size());
  }
  std::cout << total << " trainings of " << users.size()
            << " users, none repeated\n";
  // The logs name users only by pseudonym.
  for (const std::string& file : personalization_logs) {
    std::ifstream in(file);
    const std::string text((std::istreambuf_iterator<char>(in)),
                           std::istreambuf_iterator<char>());
    for (const std::string& user : users) {
      EXPECT_FALSE(absl::StrContains(text, user)) << file << " names " << user;
    }
  }
}

}  // namespace
}  // namespace taaco
