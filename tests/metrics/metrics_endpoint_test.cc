// The metrics endpoint stays answerable while idle connections are open
// (a port scan, a client that connects and says nothing), and closes those
// connections after its request timeout.
#include "common/metrics/metrics_endpoint.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace taaco::metrics {
namespace {

// A connected TCP socket to 127.0.0.1:port, or -1.
int Connect(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) !=
      0) {
    close(fd);
    return -1;
  }
  return fd;
}

// GET /metrics on a fresh connection; the reply as far as it came within
// `timeout_ms`.
std::string Scrape(int port, int timeout_ms) {
  const int fd = Connect(port);
  if (fd < 0) return "";
  const std::string request =
      "GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  if (write(fd, request.data(), request.size()) !=
      static_cast<ssize_t>(request.size())) {
    close(fd);
    return "";
  }
  std::string reply;
  char buffer[4096];
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd readable{fd, POLLIN, 0};
    const int left =
        static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                             deadline - std::chrono::steady_clock::now())
                             .count());
    if (poll(&readable, 1, std::max(left, 1)) <= 0) break;
    const ssize_t n = read(fd, buffer, sizeof(buffer));
    if (n <= 0) break;
    reply.append(buffer, static_cast<size_t>(n));
  }
  close(fd);
  return reply;
}

TEST(MetricsEndpointTest, IdleConnectionsNeitherBlindScrapesNorStayOpen) {
  absl::StatusOr<std::unique_ptr<MetricsEndpoint>> endpoint =
      MetricsEndpoint::Start("127.0.0.1:0");
  ASSERT_TRUE(endpoint.ok()) << endpoint.status();
  const int port = (*endpoint)->port();
  ASSERT_GT(port, 0);

  std::vector<int> idle;
  for (int i = 0; i < 20; ++i) {
    const int fd = Connect(port);
    ASSERT_GE(fd, 0);
    idle.push_back(fd);
  }
  // Each idle connection holds a worker; a scrape must still be answered.
  const auto start = std::chrono::steady_clock::now();
  const std::string reply = Scrape(port, 1000);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  EXPECT_TRUE(absl::StartsWith(reply, "HTTP/1.1 200")) << reply;
  EXPECT_LT(seconds, 1.0);
  std::cout << "scrape with 20 idle connections open: " << seconds << " s\n";

  // The idle connections are closed by the server once the request
  // timeout passes (read sees the end of the stream).
  const auto closed_by =
      std::chrono::steady_clock::now() +
      absl::ToChronoMilliseconds(MetricsEndpoint::kMetricsRequestTimeout) +
      std::chrono::seconds(3);
  int closed = 0;
  for (int fd : idle) {
    const int left =
        static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                             closed_by - std::chrono::steady_clock::now())
                             .count());
    pollfd readable{fd, POLLIN, 0};
    char byte;
    if (poll(&readable, 1, std::max(left, 1)) > 0 && read(fd, &byte, 1) <= 0) {
      ++closed;
    }
    close(fd);
  }
  EXPECT_EQ(closed, 20);
}

}  // namespace
}  // namespace taaco::metrics
