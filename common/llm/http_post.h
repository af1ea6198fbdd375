#ifndef TAACO_COMMON_LLM_HTTP_POST_H_
#define TAACO_COMMON_LLM_HTTP_POST_H_

#include <atomic>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace taaco {

struct HttpResponse {
  long status_code = 0;
  std::string body;
  // Seconds from a Retry-After header, when the server sent one.
  std::optional<double> retry_after_seconds;
};

// A reusable libcurl easy handle for JSON POSTs; keeping one per worker
// thread keeps connections alive between requests. Not thread-safe.
class HttpPoster {
 public:
  HttpPoster();
  ~HttpPoster();
  HttpPoster(const HttpPoster&) = delete;
  HttpPoster& operator=(const HttpPoster&) = delete;

  // POSTs `body` as application/json. Transport failures (refused, timed
  // out) are UNAVAILABLE / DEADLINE_EXCEEDED; any HTTP status is returned
  // as a response for the caller to judge. A reply body over
  // `max_reply_bytes` is cut off and the call fails (RESOURCE_EXHAUSTED):
  // an endpoint cannot make us buffer without bound. `abort`, if given,
  // ends a transfer within a fraction of a second of turning true
  // (UNAVAILABLE), e.g. at shutdown.
  absl::StatusOr<HttpResponse> Post(const std::string& url,
                                    const std::vector<std::string>& headers,
                                    const std::string& body,
                                    absl::Duration timeout,
                                    size_t max_reply_bytes,
                                    const std::atomic<bool>* abort = nullptr);

 private:
  void* curl_ = nullptr;  // CURL*, kept opaque to spare includers curl.h
};

}  // namespace taaco

#endif  // TAACO_COMMON_LLM_HTTP_POST_H_
