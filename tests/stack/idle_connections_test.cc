// Idle connections are not kept: feedback-ingest, started with a 2 s
// handshake timeout and a 3 s idle limit, drops 500 raw TCP connections
// that never start a handshake and 20 that finish the TLS handshake and
// then say nothing, answers legitimate calls meanwhile, and is back to the file
// descriptors and (within 20 MB) the memory it had before. Started with a
// cap of 100 connections, it closes the ones beyond on arrival and never
// holds more descriptors than the cap allows.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <openssl/ssl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;

int OpenDescriptors(pid_t pid) {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(
           absl::StrCat("/proc/", pid, "/fd"))) {
    (void)entry;
    ++count;
  }
  return count;
}

// A TCP connection to `address` (HOST:PORT on 127.0.0.1) that says nothing.
int ConnectSilently(const std::string& address) {
  const std::vector<std::string> parts = absl::StrSplit(address, ':');
  int port = 0;
  if (parts.size() != 2 || !absl::SimpleAtoi(parts[1], &port)) return -1;
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (fd < 0 ||
      connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof(to)) != 0) {
    if (fd >= 0) close(fd);
    return -1;
  }
  return fd;
}

TEST(IdleConnectionsTest, AreDroppedAfterTheirTimeoutsAndCostNothingAfter) {
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  options.feedback_flags = {"--handshake_timeout=2s",
                            "--max_connection_idle=3s"};
  absl::StatusOr<std::unique_ptr<TaacoStack>> started =
      TaacoStack::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  const TaacoStack& stack = **started;
  Clients clients(stack);
  testing::GiveSmallVocabulary(*clients.feedback, "idle-user");
  const pid_t pid = stack.pid(Service::kFeedback);
  const std::string address = stack.address(Service::kFeedback);
  // Settled: the import's connection from this test has gone idle and shut.
  absl::SleepFor(absl::Seconds(4));
  const int fds_before = OpenDescriptors(pid);
  const int64_t rss_before = testing::ResidentBytes(pid) / 1024;

  std::vector<int> raw;
  for (int i = 0; i < 500; ++i) {
    const int fd = ConnectSilently(address);
    ASSERT_GE(fd, 0) << i;
    raw.push_back(fd);
  }
  // TLS handshaken (h2 offered, as gRPC clients do), then silence.
  std::unique_ptr<SSL_CTX, decltype(&SSL_CTX_free)> tls(
      SSL_CTX_new(TLS_client_method()), SSL_CTX_free);
  ASSERT_NE(tls, nullptr);
  static const unsigned char kH2[] = {2, 'h', '2'};
  SSL_CTX_set_alpn_protos(tls.get(), kH2, sizeof(kH2));
  std::vector<SSL*> handshaken;
  for (int i = 0; i < 20; ++i) {
    const int fd = ConnectSilently(address);
    ASSERT_GE(fd, 0);
    SSL* ssl = SSL_new(tls.get());
    SSL_set_fd(ssl, fd);
    ASSERT_EQ(SSL_connect(ssl), 1) << i;
    handshaken.push_back(ssl);
  }
  absl::SleepFor(absl::Milliseconds(500));
  const int fds_held = OpenDescriptors(pid);
  EXPECT_GE(fds_held, fds_before + 500);

  // Meanwhile the service answers.
  for (int i = 0; i < 5; ++i) {
    absl::StatusOr<std::vector<v1::Feedback>> listed =
        testing::ListUserFeedback(*clients.feedback, "idle-user");
    EXPECT_TRUE(listed.ok()) << listed.status();
  }

  // Past both timeouts (and a margin for a loaded machine), the service
  // holds none of them.
  const absl::Time waited_from = absl::Now();
  int fds_after = OpenDescriptors(pid);
  while (fds_after > fds_before + 5 &&
         absl::Now() - waited_from < absl::Seconds(15)) {
    absl::SleepFor(absl::Milliseconds(200));
    fds_after = OpenDescriptors(pid);
  }
  const double seconds = absl::ToDoubleSeconds(absl::Now() - waited_from);
  const int64_t rss_after = testing::ResidentBytes(pid) / 1024;
  std::cout << "descriptors: " << fds_before << " before, " << fds_held
            << " with 520 idle connections, " << fds_after << " "
            << seconds + 0.5 << " s later; resident: " << rss_before / 1024
            << " MB before, " << rss_after / 1024 << " MB after\n";
  EXPECT_LE(fds_after, fds_before + 5);
  EXPECT_LT(rss_after - rss_before, 20 * 1024);
  for (int fd : raw) close(fd);
  for (SSL* ssl : handshaken) {
    close(SSL_get_fd(ssl));
    SSL_free(ssl);
  }
}

TEST(IdleConnectionsTest, BeyondTheCapAreClosedOnArrival) {
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  const int metrics_port = testing::ServiceProcess::ReserveFreePort();
  options.feedback_flags = {
      "--max_connections=100",
      absl::StrCat("--metrics_listen=127.0.0.1:", metrics_port)};
  absl::StatusOr<std::unique_ptr<TaacoStack>> started =
      TaacoStack::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  const TaacoStack& stack = **started;
  Clients clients(stack);
  testing::GiveSmallVocabulary(*clients.feedback, "capped-user");
  const pid_t pid = stack.pid(Service::kFeedback);
  const std::string address = stack.address(Service::kFeedback);
  const int fds_before = OpenDescriptors(pid);

  std::vector<int> raw;
  for (int i = 0; i < 300; ++i) {
    const int fd = ConnectSilently(address);
    ASSERT_GE(fd, 0) << i;
    raw.push_back(fd);
  }
  // Those beyond the cap are closed by the service, within a second.
  absl::SleepFor(absl::Seconds(1));
  int closed = 0;
  for (int fd : raw) {
    char byte;
    const ssize_t got = recv(fd, &byte, 1, MSG_DONTWAIT);
    if (got == 0 || (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
      ++closed;
    }
  }
  const int fds_held = OpenDescriptors(pid);
  // The test's own channel holds one place, other services' channels
  // may hold a few; a refused connection may still be closing.
  EXPECT_GE(closed, 195);
  EXPECT_LE(closed, 201);
  EXPECT_LE(fds_held, fds_before + 105);
  // The connection held before the flood serves as before.
  for (int i = 0; i < 5; ++i) {
    absl::StatusOr<std::vector<v1::Feedback>> listed =
        testing::ListUserFeedback(*clients.feedback, "capped-user");
    EXPECT_TRUE(listed.ok()) << listed.status();
  }
  const std::map<std::string, double> samples = testing::Scrape(metrics_port);
  EXPECT_GE(testing::Value(samples,
                           "taaco_connections_refused_total{"
                           "service=\"feedback-ingest\"}"),
            closed);
  EXPECT_LE(testing::Value(samples,
                           "taaco_connections_open{"
                           "service=\"feedback-ingest\"}"),
            100);
  std::cout << "descriptors: " << fds_before << " before, " << fds_held
            << " with 300 connections offered to a cap of 100; " << closed
            << " closed on arrival\n";
  for (int fd : raw) close(fd);
}

}  // namespace
}  // namespace taaco
