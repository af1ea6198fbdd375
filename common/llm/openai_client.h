#ifndef TAACO_COMMON_LLM_OPENAI_CLIENT_H_
#define TAACO_COMMON_LLM_OPENAI_CLIENT_H_

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "common/llm/http_post.h"
#include "common/util/token_bucket.h"

namespace taaco {

struct OpenAiClientOptions {
  // e.g. "http://127.0.0.1:8000/v1" (OpenAI, vLLM, llama.cpp, Ollama).
  std::string base_url;
  std::string model;
  // The key itself (read from the environment by the caller); never logged.
  std::string api_key;
  absl::Duration request_timeout = absl::Seconds(30);
  // Attempts per call, counting the first.
  int max_attempts = 4;
  absl::Duration initial_backoff = absl::Milliseconds(250);
  absl::Duration max_backoff = absl::Seconds(20);
  // Caps any server-requested Retry-After, so one answer cannot park a
  // worker for minutes.
  absl::Duration max_retry_after = absl::Seconds(60);
  // HTTP requests a second at most, retries included, over all threads
  // (0: no limit): what one service may spend.
  double max_requests_per_second = 0;
  // A reply body larger than this fails the call.
  size_t max_reply_bytes = size_t{1} << 20;
};

struct OpenAiClientStats {
  int64_t requests = 0;  // HTTP requests sent, retries included
  int64_t retries = 0;
  int64_t failures = 0;         // calls that gave up
  double total_latency_ms = 0;  // of successful calls, retries included
  int64_t successes = 0;
};

// A blocking client for the OpenAI-compatible chat-completions and
// embeddings endpoints with retries: 429, 5xx, timeouts and connection
// errors are retried with exponential backoff and full jitter, honouring
// Retry-After. Replies are untrusted: any shape that is not the documented
// one, a number that is not finite, a body over max_reply_bytes, is an
// error of that call, never an exception. Thread-safe; each calling thread
// keeps its own connection, so concurrency is whatever the caller's thread
// pool allows.
class OpenAiClient {
 public:
  explicit OpenAiClient(OpenAiClientOptions options);

  // The assistant's text for one user message (temperature 0).
  absl::StatusOr<std::string> Complete(const std::string& user_message,
                                       int max_tokens = 16);

  // One vector per input text.
  absl::StatusOr<std::vector<std::vector<float>>> Embed(
      const std::vector<std::string>& texts);

  OpenAiClientStats stats() const;
  const OpenAiClientOptions& options() const { return options_; }

  // From now on no request starts, waits end, and transfers in progress
  // are abandoned: calls fail with UNAVAILABLE (at shutdown).
  void Stop();

  // The assistant's text in a chat-completions reply body.
  static absl::StatusOr<std::string> ParseCompletion(const std::string& body);
  // The vectors of an embeddings reply body for `count` inputs.
  static absl::StatusOr<std::vector<std::vector<float>>> ParseEmbeddings(
      const std::string& body, size_t count);

 private:
  absl::StatusOr<std::string> PostWithRetries(const std::string& path,
                                              const std::string& body,
                                              size_t max_reply_bytes);
  absl::Duration Backoff(int attempt);
  // Waits for the rate limit; false if stopped meanwhile.
  bool AwaitRequestSlot();

  OpenAiClientOptions options_;
  mutable absl::Mutex stats_mutex_;
  OpenAiClientStats stats_ ABSL_GUARDED_BY(stats_mutex_);
  std::atomic<uint64_t> jitter_state_{0x9e3779b97f4a7c15ULL};
  absl::Mutex rate_mutex_;
  TokenBucket rate_ ABSL_GUARDED_BY(rate_mutex_);
  std::atomic<bool> stopping_{false};
  absl::Notification stopped_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_LLM_OPENAI_CLIENT_H_
