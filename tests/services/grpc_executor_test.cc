// ConfigureGrpcExecutor stops gRPC's default-executor threads, and a server
// keeps answering concurrent calls without them.
#include "common/server/grpc_executor.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/server/service_host.h"
#include "grpc/grpc.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

// Threads of this process named like gRPC's executor threads.
int ExecutorThreads() {
  int count = 0;
  for (const auto& task :
       std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream comm(task.path() / "comm");
    std::string name;
    std::getline(comm, name);
    if (name.rfind("default-execut", 0) == 0) ++count;
  }
  return count;
}

TEST(GrpcExecutorTest, ExecutorThreadsStopAndCallsStillWork) {
  grpc_init();
  // The executor's thread names itself once it runs.
  const absl::Time give_up = absl::Now() + absl::Seconds(10);
  while (ExecutorThreads() == 0 && absl::Now() < give_up) {
    absl::SleepFor(absl::Milliseconds(1));
  }
  ASSERT_GT(ExecutorThreads(), 0) << "gRPC starts its executor in grpc_init";
  ConfigureGrpcExecutor();
  EXPECT_EQ(ExecutorThreads(), 0);

  ServiceHost host("executor-test");
  ASSERT_TRUE(host.Start("127.0.0.1:0", "").ok());
  auto channel = grpc::CreateChannel(absl::StrCat("127.0.0.1:", host.port()),
                                     grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  // Four callers at once on one connection: the transport work that would
  // have gone to the executor now runs on the threads themselves.
  std::vector<std::thread> callers;
  std::vector<int> serving(4, 0);
  for (int t = 0; t < 4; ++t) {
    callers.emplace_back([&, t] {
      for (int i = 0; i < 200; ++i) {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() +
                             std::chrono::seconds(10));
        grpc::health::v1::HealthCheckRequest request;
        grpc::health::v1::HealthCheckResponse response;
        if (health->Check(&context, request, &response).ok() &&
            response.status() ==
                grpc::health::v1::HealthCheckResponse::SERVING) {
          ++serving[t];
        }
      }
    });
  }
  for (std::thread& caller : callers) caller.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(serving[t], 200) << "caller " << t;
  EXPECT_EQ(ExecutorThreads(), 0);
  host.Shutdown(1);
}

}  // namespace
}  // namespace taaco
