#ifndef TAACO_COMMON_TESTING_FAKE_LLM_SERVER_H_
#define TAACO_COMMON_TESTING_FAKE_LLM_SERVER_H_

#include <atomic>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "nlohmann/json.hpp"

namespace taaco::testing {

// What the fake answers to one request.
struct FakeReply {
  int status = 200;
  std::string body;
  std::vector<std::string> headers;  // e.g. "Retry-After: 1"
  absl::Duration delay = absl::ZeroDuration();
  bool hang = false;  // never answer (until the server stops)

  // A chat-completions answer whose message content is `content`.
  static FakeReply Chat(const std::string& content);
  // An embeddings answer with these vectors.
  static FakeReply Embeddings(const std::vector<std::vector<float>>& vectors);
  static FakeReply Status(int status, const std::string& message);
};

// A small HTTP/1.1 server on 127.0.0.1 speaking the OpenAI chat-completions
// and embeddings JSON, for tests and benchmarks of LLM clients. Each
// connection gets a thread; keep-alive is supported. The responder decides
// every reply (good answers, garbage, 429, 500, hangs, delays).
class FakeLlmServer {
 public:
  using Responder = std::function<FakeReply(const std::string& path,
                                            const nlohmann::json& body)>;

  explicit FakeLlmServer(Responder responder);
  ~FakeLlmServer();

  absl::Status Start();
  void Stop();

  // "http://127.0.0.1:<port>/v1"
  std::string base_url() const;
  int64_t requests() const { return requests_.load(); }
  // The prompts (user message contents) received, in arrival order.
  std::vector<std::string> prompts() const;

  // Replaces the responder while running.
  void set_responder(Responder responder);

 private:
  void AcceptLoop();
  void Serve(int fd);
  FakeReply Reply(const std::string& path, const std::string& body);

  mutable absl::Mutex mutex_;
  Responder responder_ ABSL_GUARDED_BY(mutex_);
  std::vector<std::string> prompts_ ABSL_GUARDED_BY(mutex_);
  std::vector<std::thread> connections_ ABSL_GUARDED_BY(mutex_);
  std::vector<int> open_fds_ ABSL_GUARDED_BY(mutex_);
  std::atomic<bool> stopping_{false};
  std::atomic<int64_t> requests_{0};
  int listen_fd_ = -1;
  int port_ = 0;
  std::thread acceptor_;
};

}  // namespace taaco::testing

#endif  // TAACO_COMMON_TESTING_FAKE_LLM_SERVER_H_
