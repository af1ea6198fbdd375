#include "common/testing/fake_llm_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"

namespace taaco::testing {

using json = nlohmann::json;

FakeReply FakeReply::Chat(const std::string& content) {
  const json body = {
      {"id", "chatcmpl-fake"},
      {"object", "chat.completion"},
      {"model", "fake"},
      {"choices",
       json::array({{{"index", 0},
                     {"message", {{"role", "assistant"}, {"content", content}}},
                     {"finish_reason", "stop"}}})},
  };
  return {200, body.dump(), {}, absl::ZeroDuration(), false};
}

FakeReply FakeReply::Embeddings(
    const std::vector<std::vector<float>>& vectors) {
  json data = json::array();
  for (size_t i = 0; i < vectors.size(); ++i) {
    data.push_back(
        {{"object", "embedding"}, {"index", i}, {"embedding", vectors[i]}});
  }
  const json body = {
      {"object", "list"}, {"data", data}, {"model", "fake-embed"}};
  return {200, body.dump(), {}, absl::ZeroDuration(), false};
}

FakeReply FakeReply::Status(int status, const std::string& message) {
  const json body = {{"error", {{"message", message}}}};
  return {status, body.dump(), {}, absl::ZeroDuration(), false};
}

FakeLlmServer::FakeLlmServer(Responder responder)
    : responder_(std::move(responder)) {}

FakeLlmServer::~FakeLlmServer() { Stop(); }

absl::Status FakeLlmServer::Start() {
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  if (listen_fd_ < 0) return absl::InternalError("socket failed");
  const int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&address),
           sizeof(address)) != 0 ||
      listen(listen_fd_, 512) != 0) {
    return absl::InternalError(
        absl::StrCat("bind/listen: ", std::strerror(errno)));
  }
  socklen_t length = sizeof(address);
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length);
  port_ = ntohs(address.sin_port);
  acceptor_ = std::thread([this] { AcceptLoop(); });
  return absl::OkStatus();
}

void FakeLlmServer::Stop() {
  if (stopping_.exchange(true)) return;
  if (listen_fd_ >= 0) shutdown(listen_fd_, SHUT_RDWR);
  if (acceptor_.joinable()) acceptor_.join();
  if (listen_fd_ >= 0) close(listen_fd_);
  std::vector<std::thread> connections;
  {
    absl::MutexLock lock(&mutex_);
    for (int fd : open_fds_) shutdown(fd, SHUT_RDWR);
    connections.swap(connections_);
  }
  for (std::thread& thread : connections) thread.join();
}

std::string FakeLlmServer::base_url() const {
  return absl::StrCat("http://127.0.0.1:", port_, "/v1");
}

std::vector<std::string> FakeLlmServer::prompts() const {
  absl::MutexLock lock(&mutex_);
  return prompts_;
}

void FakeLlmServer::set_responder(Responder responder) {
  absl::MutexLock lock(&mutex_);
  responder_ = std::move(responder);
}

void FakeLlmServer::AcceptLoop() {
  while (!stopping_.load()) {
    pollfd poll_fd{listen_fd_, POLLIN, 0};
    if (poll(&poll_fd, 1, 100) <= 0) continue;
    const int fd = accept(listen_fd_, nullptr, nullptr);
    if (fd < 0) continue;
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    absl::MutexLock lock(&mutex_);
    open_fds_.push_back(fd);
    connections_.emplace_back([this, fd] { Serve(fd); });
  }
}

FakeReply FakeLlmServer::Reply(const std::string& path,
                               const std::string& body) {
  const json parsed = json::parse(body.begin(), body.end(), nullptr, false);
  Responder responder;
  {
    absl::MutexLock lock(&mutex_);
    if (!parsed.is_discarded() && parsed.contains("messages") &&
        parsed["messages"].is_array() && !parsed["messages"].empty()) {
      prompts_.push_back(parsed["messages"].back().value("content", ""));
    }
    responder = responder_;
  }
  if (parsed.is_discarded()) return FakeReply::Status(400, "body is not JSON");
  return responder(path, parsed);
}

void FakeLlmServer::Serve(int fd) {
  std::string buffer;
  char chunk[16384];
  while (!stopping_.load()) {
    // Read one request: headers, then Content-Length bytes of body.
    size_t header_end;
    while ((header_end = buffer.find("\r\n\r\n")) == std::string::npos) {
      const ssize_t n = recv(fd, chunk, sizeof(chunk), 0);
      if (n <= 0) goto done;
      buffer.append(chunk, n);
    }
    {
      const std::string head = buffer.substr(0, header_end);
      std::vector<std::string> lines = absl::StrSplit(head, "\r\n");
      std::vector<std::string> request_line = absl::StrSplit(lines[0], ' ');
      const std::string path = request_line.size() > 1 ? request_line[1] : "/";
      size_t content_length = 0;
      for (const std::string& line : lines) {
        if (absl::StartsWithIgnoreCase(line, "content-length:")) {
          // A malformed length reads as none: the body is then ignored.
          if (!absl::SimpleAtoi(absl::StripAsciiWhitespace(line.substr(15)),
                                &content_length)) {
            content_length = 0;
          }
        }
      }
      while (buffer.size() < header_end + 4 + content_length) {
        const ssize_t n = recv(fd, chunk, sizeof(chunk), 0);
        if (n <= 0) goto done;
        buffer.append(chunk, n);
      }
      const std::string body = buffer.substr(header_end + 4, content_length);
      buffer.erase(0, header_end + 4 + content_length);
      requests_.fetch_add(1);

      const FakeReply reply = Reply(path, body);
      const absl::Time until = absl::Now() + reply.delay;
      while ((reply.hang || absl::Now() < until) && !stopping_.load()) {
        absl::SleepFor(std::min(absl::Milliseconds(10),
                                until - absl::Now() + absl::Milliseconds(1)));
      }
      if (stopping_.load()) break;
      std::string response =
          absl::StrCat("HTTP/1.1 ", reply.status, " Fake\r\n",
                       "Content-Type: application/json\r\n",
                       "Content-Length: ", reply.body.size(), "\r\n");
      for (const std::string& header : reply.headers) {
        absl::StrAppend(&response, header, "\r\n");
      }
      absl::StrAppend(&response, "\r\n", reply.body);
      size_t sent = 0;
      while (sent < response.size()) {
        const ssize_t n = send(fd, response.data() + sent,
                               response.size() - sent, MSG_NOSIGNAL);
        if (n <= 0) goto done;
        sent += n;
      }
    }
  }
done : {
  absl::MutexLock lock(&mutex_);
  std::erase(open_fds_, fd);
}
  close(fd);
}

}  // namespace taaco::testing
