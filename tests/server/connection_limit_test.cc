// ConnectionLimit on a real gRPC server in this process: connections beyond
// the cap are closed as they arrive, places come back when connections
// close, and calls on the connections held go on meanwhile.
#include "common/server/connection_limit.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {
namespace {

class ConnectionLimitTest : public ::testing::Test {
 protected:
  void StartServer(int max_connections) {
    limit_ =
        ConnectionLimit::Create("test", max_connections, absl::ZeroDuration());
    grpc::EnableDefaultHealthCheckService(true);
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(),
                             &port_);
    builder.SetOption(limit_->BuilderOption());
    // A synchronous server needs one service of its own beside health.
    builder.RegisterService(&unanswered_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_GT(port_, 0);
  }

  void TearDown() override {
    for (int fd : raw_) close(fd);
    if (server_ != nullptr) server_->Shutdown();
  }

  // A TCP connection that says nothing; -1 if it could not connect.
  int ConnectSilently() {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(static_cast<uint16_t>(port_));
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof(to)) != 0) {
      close(fd);
      return -1;
    }
    raw_.push_back(fd);
    return fd;
  }

  // Whether the server closed `fd` within `patience` (what it sent
  // before, such as HTTP/2 settings, is read and ignored).
  static bool ClosedBy(int fd, absl::Duration patience) {
    const absl::Time until = absl::Now() + patience;
    char buffer[4096];
    while (absl::Now() < until) {
      pollfd readable{fd, POLLIN, 0};
      const int ready = poll(
          &readable, 1,
          static_cast<int>(absl::ToInt64Milliseconds(until - absl::Now())) + 1);
      if (ready <= 0) continue;
      const ssize_t got = recv(fd, buffer, sizeof(buffer), MSG_DONTWAIT);
      if (got == 0) return true;
      if (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return true;
    }
    return false;
  }

  static grpc::Status CheckHealth(
      const std::shared_ptr<grpc::Channel>& channel) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::seconds(3));
    grpc::health::v1::HealthCheckRequest request;  // the server as a whole
    grpc::health::v1::HealthCheckResponse response;
    return grpc::health::v1::Health::NewStub(channel)->Check(&context, request,
                                                             &response);
  }

  std::shared_ptr<grpc::Channel> NewChannel() {
    grpc::ChannelArguments arguments;
    // Its own connection, not one shared with the test's other channels.
    arguments.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    return grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", port_),
                                     grpc::InsecureChannelCredentials(),
                                     arguments);
  }

  v1::ConceptScoring::Service unanswered_;
  std::shared_ptr<ConnectionLimit> limit_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  std::vector<int> raw_;
};

TEST_F(ConnectionLimitTest, ConnectionsBeyondTheCapAreClosedOnArrival) {
  StartServer(3);
  std::vector<int> held;
  for (int i = 0; i < 3; ++i) held.push_back(ConnectSilently());
  std::vector<int> beyond;
  for (int i = 0; i < 2; ++i) beyond.push_back(ConnectSilently());
  for (int fd : beyond) {
    ASSERT_GE(fd, 0);
    EXPECT_TRUE(ClosedBy(fd, absl::Seconds(5)));
  }
  for (int fd : held) {
    ASSERT_GE(fd, 0);
    EXPECT_FALSE(ClosedBy(fd, absl::Milliseconds(300)));
  }
  EXPECT_EQ(limit_->refused(), 2);
  EXPECT_EQ(limit_->OpenConnections(), 3);
}

TEST_F(ConnectionLimitTest, AClosedConnectionFreesItsPlace) {
  StartServer(2);
  const int first = ConnectSilently();
  const int second = ConnectSilently();
  ASSERT_GE(first, 0);
  ASSERT_GE(second, 0);
  EXPECT_FALSE(ClosedBy(second, absl::Milliseconds(300)));
  // The server closes its side once it reads the end of the stream.
  shutdown(first, SHUT_WR);
  const absl::Time until = absl::Now() + absl::Seconds(5);
  while (limit_->OpenConnections() > 1 && absl::Now() < until) {
    absl::SleepFor(absl::Milliseconds(20));
  }
  EXPECT_EQ(limit_->OpenConnections(), 1);
  const int third = ConnectSilently();
  ASSERT_GE(third, 0);
  EXPECT_FALSE(ClosedBy(third, absl::Milliseconds(300)));
  EXPECT_EQ(limit_->refused(), 0);
}

TEST_F(ConnectionLimitTest, CallsOnHeldConnectionsGoOnWhileNewOnesAreRefused) {
  StartServer(4);
  std::shared_ptr<grpc::Channel> robot = NewChannel();
  ASSERT_TRUE(CheckHealth(robot).ok());
  for (int i = 0; i < 3; ++i) ASSERT_GE(ConnectSilently(), 0);
  // The cap is reached: a newcomer is refused ...
  std::shared_ptr<grpc::Channel> newcomer = NewChannel();
  EXPECT_FALSE(CheckHealth(newcomer).ok());
  EXPECT_GE(limit_->refused(), 1);
  // ... while the robot's connection serves every call.
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(CheckHealth(robot).ok()) << i;
  }
  // Once the idle connections go, the newcomer gets in.
  for (int fd : raw_) close(fd);
  raw_.clear();
  const absl::Time until = absl::Now() + absl::Seconds(10);
  grpc::Status status = CheckHealth(newcomer);
  while (!status.ok() && absl::Now() < until) {
    absl::SleepFor(absl::Milliseconds(100));
    status = CheckHealth(newcomer);
  }
  EXPECT_TRUE(status.ok()) << status.error_message();
}

TEST(DescriptorLimitTest,
     IsRaisedTowardsTheWantedCountButNotBeyondTheHardLimit) {
  rlimit before{};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &before), 0);
  ASSERT_NE(before.rlim_max, RLIM_INFINITY) << "the test needs a hard limit";
  const auto hard = static_cast<int64_t>(before.rlim_max);
  EXPECT_EQ(RaiseDescriptorLimit(hard + 1000), hard);
  EXPECT_EQ(RaiseDescriptorLimit(16), hard);  // never lowered
}

}  // namespace
}  // namespace taaco
