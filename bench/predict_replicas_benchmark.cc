// Predicts answered per second by the personalization binary in two
// deployments, in one run: one replica on SQLite files, and three replicas
// sharing a throwaway PostgreSQL server on loopback (concept-scoring and
// feedback-ingest on it too). Callers reach the replicas through one
// channel balancing round robin, as robots do through a headless Service;
// each caller waits for its answer before sending the next.
//   build/bin/predict_replicas_benchmark --concurrency=16 --seconds=5
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/synchronization/mutex.h"
#include "common/testing/postgres_server.h"
#include "common/testing/service_process.h"
#include "grpcpp/grpcpp.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

ABSL_FLAG(int, concurrency, 16, "Callers, each with one call in flight");
ABSL_FLAG(int, seconds, 5, "Measuring time per deployment");
ABSL_FLAG(int, users, 8, "Households with a trained model");

namespace taaco {
namespace {

using ::taaco::testing::ServiceProcess;

struct Deployment {
  std::vector<std::unique_ptr<ServiceProcess>> processes;
  std::vector<std::string> personalization;
};

struct Throughput {
  double per_second = 0;
  double p50_us = 0;
  double p99_us = 0;
  int64_t failed = 0;
};

// Starts concept-scoring, feedback-ingest and `replicas` personalization
// processes, on `databases` (three postgresql:// URLs) or on SQLite files
// when it is empty.
absl::StatusOr<Deployment> StartDeployment(
    int replicas, const std::vector<std::string>& databases) {
  Deployment deployment;
  auto db_flag = [&](int service) {
    return databases.empty()
               ? std::vector<std::string>{}
               : std::vector<std::string>{"--db=" + databases[service]};
  };
  absl::StatusOr<std::unique_ptr<ServiceProcess>> scoring =
      ServiceProcess::Start("taaco-concept-scoring", db_flag(0));
  if (!scoring.ok()) return scoring.status();
  const std::string scoring_address = (*scoring)->address();
  deployment.processes.push_back(*std::move(scoring));
  std::vector<std::string> feedback_address = {
      absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort())};
  for (int r = 0; r < replicas; ++r) {
    deployment.personalization.push_back(
        absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort()));
  }
  for (const std::string& address : deployment.personalization) {
    std::vector<std::string> flags = db_flag(1);
    flags.push_back("--scoring_addr=" + scoring_address);
    flags.push_back("--feedback_addr=" + feedback_address[0]);
    flags.push_back("--config_overrides=max_epochs=30");
    flags.push_back("--prior_retrain_interval=0");
    absl::StatusOr<std::unique_ptr<ServiceProcess>> process =
        ServiceProcess::Start("taaco-personalization", flags, address);
    if (!process.ok()) return process.status();
    deployment.processes.push_back(*std::move(process));
  }
  std::vector<std::string> flags = db_flag(2);
  flags.push_back("--personalization_addr=ipv4:" +
                  absl::StrJoin(deployment.personalization, ","));
  flags.push_back("--retrain_quiet_ms=100");
  absl::StatusOr<std::unique_ptr<ServiceProcess>> feedback =
      ServiceProcess::Start("taaco-feedback-ingest", flags,
                            feedback_address[0]);
  if (!feedback.ok()) return feedback.status();
  deployment.processes.push_back(*std::move(feedback));
  return deployment;
}

// Gives every user the small vocabulary (with one task) and three more
// pieces of feedback, and
// waits until their models serve.
absl::Status TrainUsers(const Deployment& deployment, int users) {
  auto feedback = v1::FeedbackIngest::NewStub(
      grpc::CreateChannel(deployment.processes.back()->address(),
                          grpc::InsecureChannelCredentials()));
  auto personalization = v1::Personalization::NewStub(
      testing::RoundRobinChannel(deployment.personalization));
  for (int u = 0; u < users; ++u) {
    const std::string user = absl::StrCat("household-", u);
    const v1::ImportPersonaRequest import =
        testing::SmallVocabularyImport(user);
    grpc::ClientContext context;
    context.set_deadline(testing::In(30));
    v1::ImportPersonaResponse imported;
    if (grpc::Status status =
            feedback->ImportPersona(&context, import, &imported);
        !status.ok()) {
      return absl::InternalError("ImportPersona: " + status.error_message());
    }
    for (int i = 1; i <= 3; ++i) {
      v1::SubmitFeedbackResponse response;
      if (grpc::Status status = testing::Submit(
              *feedback,
              testing::SmallTask(
                  user, i,
                  i == 2 ? v1::ADAPTATION_REMIND : v1::ADAPTATION_DO_NOW),
              &response);
          !status.ok()) {
        return absl::InternalError("SubmitFeedback: " + status.error_message());
      }
    }
  }
  for (int u = 0; u < users; ++u) {
    absl::StatusOr<v1::ModelInfo> model = testing::WaitForModel(
        *personalization, absl::StrCat("household-", u), 4, 120);
    if (!model.ok()) return model.status();
  }
  return absl::OkStatus();
}

Throughput Measure(const std::vector<std::string>& addresses, int users,
                   int concurrency, int seconds) {
  auto stub =
      v1::Personalization::NewStub(testing::RoundRobinChannel(addresses));
  std::atomic<bool> measuring{false}, stop{false};
  std::atomic<int64_t> failed{0};
  absl::Mutex mutex;
  std::vector<double> latencies_us;
  std::vector<std::thread> callers;
  for (int c = 0; c < concurrency; ++c) {
    callers.emplace_back([&, c] {
      std::vector<double> mine;
      for (int64_t i = 0; !stop.load(); ++i) {
        const v1::PredictRequest request =
            testing::SmallPredict(absl::StrCat("household-", (c + i) % users));
        v1::PredictResponse response;
        const auto start = std::chrono::steady_clock::now();
        const grpc::Status status = testing::Predict(*stub, request, &response);
        const double us = std::chrono::duration<double, std::micro>(
                              std::chrono::steady_clock::now() - start)
                              .count();
        if (!measuring.load()) continue;
        if (status.ok()) {
          mine.push_back(us);
        } else {
          ++failed;
        }
      }
      absl::MutexLock lock(&mutex);
      latencies_us.insert(latencies_us.end(), mine.begin(), mine.end());
    });
  }
  // Warm-up: every replica loads the models it is asked for.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  measuring = true;
  const auto start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::seconds(seconds));
  measuring = false;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  stop = true;
  for (std::thread& caller : callers) caller.join();
  Throughput out;
  out.failed = failed.load();
  if (latencies_us.empty()) return out;
  std::sort(latencies_us.begin(), latencies_us.end());
  out.per_second = latencies_us.size() / elapsed;
  out.p50_us = latencies_us[latencies_us.size() / 2];
  out.p99_us = latencies_us[latencies_us.size() * 99 / 100];
  return out;
}

int Run() {
  const int concurrency = absl::GetFlag(FLAGS_concurrency);
  const int seconds = absl::GetFlag(FLAGS_seconds);
  const int users = absl::GetFlag(FLAGS_users);

  Throughput on_sqlite;
  {
    absl::StatusOr<Deployment> sqlite = StartDeployment(1, {});
    absl::Status trained =
        sqlite.ok() ? TrainUsers(*sqlite, users) : sqlite.status();
    if (!trained.ok()) {
      std::fprintf(stderr, "SQLite deployment: %s\n",
                   trained.ToString().c_str());
      return 1;
    }
    on_sqlite = Measure(sqlite->personalization, users, concurrency, seconds);
  }

  absl::StatusOr<std::unique_ptr<testing::PostgresServer>> server =
      testing::PostgresServer::Start();
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 1;
  }
  std::vector<std::string> databases;
  for (const char* name : {"scores", "models", "feedback"}) {
    absl::StatusOr<std::string> url = (*server)->CreateDatabase(name);
    if (!url.ok()) return 1;
    databases.push_back(*url);
  }
  Throughput on_postgres;
  {
    absl::StatusOr<Deployment> shared = StartDeployment(3, databases);
    absl::Status trained =
        shared.ok() ? TrainUsers(*shared, users) : shared.status();
    if (!trained.ok()) {
      std::fprintf(stderr, "PostgreSQL deployment: %s\n",
                   trained.ToString().c_str());
      return 1;
    }
    on_postgres = Measure(shared->personalization, users, concurrency, seconds);
  }
  std::printf(
      "Predict, concurrency %d, %d users, %d s each, client and servers on "
      "%u hardware threads\n",
      concurrency, users, seconds, std::thread::hardware_concurrency());
  std::printf(
      "  1 replica, SQLite:       %8.0f/s  p50 %6.0f us  p99 %6.0f us"
      "  failed %lld\n",
      on_sqlite.per_second, on_sqlite.p50_us, on_sqlite.p99_us,
      static_cast<long long>(on_sqlite.failed));
  std::printf(
      "  3 replicas, PostgreSQL:  %8.0f/s  p50 %6.0f us  p99 %6.0f us"
      "  failed %lld  (%.2fx)\n",
      on_postgres.per_second, on_postgres.p50_us, on_postgres.p99_us,
      static_cast<long long>(on_postgres.failed),
      on_sqlite.per_second > 0 ? on_postgres.per_second / on_sqlite.per_second
                               : 0.0);
  return 0;
}

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  return taaco::Run();
}
