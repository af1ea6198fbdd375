// SubmitFeedback acknowledged per second through the feedback-ingest
// binary on each storage engine, in one run: an SQLite file, and a
// throwaway PostgreSQL server on loopback (one replica, then two sharing
// it). Every caller waits for its acknowledgement (committed) before
// sending the next, as a caregiver app does.
//   build/bin/feedback_engine_benchmark --concurrency=64 --seconds=5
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
#include "common/testing/postgres_server.h"
#include "common/testing/service_process.h"
#include "grpcpp/grpcpp.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"

ABSL_FLAG(int, concurrency, 64, "Callers, each with one call in flight");
ABSL_FLAG(int, seconds, 5, "Measuring time per configuration");

namespace taaco {
namespace {

v1::SubmitFeedbackRequest Task(const std::string& user, int64_t index) {
  v1::SubmitFeedbackRequest request;
  request.set_user_id(user);
  request.set_client_request_id(absl::StrCat(user, "-", index));
  v1::Task* task = request.mutable_task();
  task->set_action(absl::StrCat("wiping the table ", index));
  task->set_activity("cleaning");
  task->add_objects("table");
  task->add_locations("kitchen");
  request.add_preferences()->set_adaptation(v1::ADAPTATION_DO_NOW);
  return request;
}

// Acknowledged submissions per second, callers spread over `addresses`.
double Measure(const std::vector<std::string>& addresses, int concurrency,
               int seconds, const std::string& tag) {
  std::vector<std::unique_ptr<v1::FeedbackIngest::Stub>> stubs;
  for (const std::string& address : addresses) {
    stubs.push_back(v1::FeedbackIngest::NewStub(
        grpc::CreateChannel(address, grpc::InsecureChannelCredentials())));
  }
  std::atomic<int64_t> acknowledged{0}, failed{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> callers;
  for (int c = 0; c < concurrency; ++c) {
    callers.emplace_back([&, c] {
      v1::FeedbackIngest::Stub& stub = *stubs[c % stubs.size()];
      // Users spread like households: many, each with a little feedback.
      const std::string user = absl::StrCat(tag, "-user-", c);
      for (int64_t i = 0; !stop.load(); ++i) {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() +
                             std::chrono::seconds(10));
        v1::SubmitFeedbackResponse response;
        if (stub.SubmitFeedback(&context, Task(user, i), &response).ok()) {
          ++acknowledged;
        } else {
          ++failed;
        }
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // warm-up
  const int64_t start_count = acknowledged.load();
  const auto start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::seconds(seconds));
  const int64_t count = acknowledged.load() - start_count;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  stop = true;
  for (std::thread& caller : callers) caller.join();
  if (failed.load() > 0) {
    std::fprintf(stderr, "%s: %lld failed calls\n", tag.c_str(),
                 static_cast<long long>(failed.load()));
  }
  return count / elapsed;
}

int Run() {
  const int concurrency = absl::GetFlag(FLAGS_concurrency);
  const int seconds = absl::GetFlag(FLAGS_seconds);
  const std::vector<std::string> no_personalization = {
      "--personalization_addr=127.0.0.1:1"};
  auto sqlite = testing::ServiceProcess::Start("taaco-feedback-ingest",
                                               no_personalization);
  if (!sqlite.ok()) {
    std::fprintf(stderr, "%s\n", sqlite.status().ToString().c_str());
    return 1;
  }
  const double on_sqlite =
      Measure({(*sqlite)->address()}, concurrency, seconds, "sqlite");
  sqlite->reset();

  auto server = testing::PostgresServer::Start();
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 1;
  }
  absl::StatusOr<std::string> url = (*server)->CreateDatabase("bench");
  if (!url.ok()) return 1;
  std::vector<std::string> flags = no_personalization;
  flags.push_back(absl::StrCat("--db=", *url));
  auto first = testing::ServiceProcess::Start("taaco-feedback-ingest", flags);
  auto second = testing::ServiceProcess::Start("taaco-feedback-ingest", flags);
  if (!first.ok() || !second.ok()) return 1;
  const double on_postgres =
      Measure({(*first)->address()}, concurrency, seconds, "pg1");
  const double on_two = Measure({(*first)->address(), (*second)->address()},
                                concurrency, seconds, "pg2");
  std::printf("SubmitFeedback acknowledged/s, concurrency %d, %d s each\n",
              concurrency, seconds);
  std::printf("  SQLite file, one replica:         %8.0f\n", on_sqlite);
  std::printf("  PostgreSQL, one replica:          %8.0f  (%.2fx SQLite)\n",
              on_postgres, on_postgres / on_sqlite);
  std::printf("  PostgreSQL, two replicas:         %8.0f  (%.2fx SQLite)\n",
              on_two, on_two / on_sqlite);
  return 0;
}

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  return taaco::Run();
}
