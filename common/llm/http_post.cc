#include "common/llm/http_post.h"

#include <curl/curl.h>

#include <cstdlib>
#include <mutex>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"

namespace taaco {
namespace {

void InitCurlOnce() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

struct BodySink {
  std::string* body;
  size_t max_bytes;
  bool too_large = false;
};

size_t AppendBody(char* data, size_t size, size_t count, void* user) {
  auto* sink = static_cast<BodySink*>(user);
  const size_t bytes = size * count;
  if (sink->body->size() + bytes > sink->max_bytes) {
    sink->too_large = true;
    return 0;  // makes libcurl end the transfer
  }
  sink->body->append(data, bytes);
  return bytes;
}

int CheckAbort(void* user, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
  const auto* abort = static_cast<const std::atomic<bool>*>(user);
  return abort != nullptr && abort->load(std::memory_order_relaxed) ? 1 : 0;
}

size_t ReadHeader(char* data, size_t size, size_t count, void* user) {
  absl::string_view line(data, size * count);
  auto* response = static_cast<HttpResponse*>(user);
  if (absl::StartsWithIgnoreCase(line, "retry-after:")) {
    absl::string_view value = absl::StripAsciiWhitespace(
        line.substr(std::string("retry-after:").size()));
    double seconds = 0;
    // Only the delta-seconds form; an HTTP date falls back to our backoff.
    if (absl::SimpleAtod(value, &seconds) && seconds >= 0) {
      response->retry_after_seconds = seconds;
    }
  }
  return size * count;
}

}  // namespace

HttpPoster::HttpPoster() {
  InitCurlOnce();
  curl_ = curl_easy_init();
}

HttpPoster::~HttpPoster() { curl_easy_cleanup(static_cast<CURL*>(curl_)); }

absl::StatusOr<HttpResponse> HttpPoster::Post(
    const std::string& url, const std::vector<std::string>& headers,
    const std::string& body, absl::Duration timeout, size_t max_reply_bytes,
    const std::atomic<bool>* abort) {
  CURL* curl = static_cast<CURL*>(curl_);
  if (curl == nullptr) return absl::InternalError("curl_easy_init failed");
  curl_easy_reset(curl);
  HttpResponse response;
  curl_slist* header_list = nullptr;
  header_list =
      curl_slist_append(header_list, "Content-Type: application/json");
  for (const std::string& header : headers) {
    header_list = curl_slist_append(header_list, header.c_str());
  }
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, header_list);
  curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.data());
  curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE,
                   static_cast<curl_off_t>(body.size()));
  BodySink sink{&response.body, max_reply_bytes};
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, AppendBody);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &sink);
  curl_easy_setopt(curl, CURLOPT_XFERINFOFUNCTION, CheckAbort);
  curl_easy_setopt(curl, CURLOPT_XFERINFODATA,
                   const_cast<std::atomic<bool>*>(abort));
  curl_easy_setopt(curl, CURLOPT_NOPROGRESS, 0L);
  curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, ReadHeader);
  curl_easy_setopt(curl, CURLOPT_HEADERDATA, &response);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS,
                   static_cast<long>(absl::ToInt64Milliseconds(timeout)));
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS,
                   static_cast<long>(absl::ToInt64Milliseconds(timeout)));
  // Signals are unsafe in multi-threaded servers; name resolution then
  // cannot be interrupted, which the total timeout still bounds.
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
  const CURLcode code = curl_easy_perform(curl);
  curl_slist_free_all(header_list);
  if (sink.too_large) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "reply of ", url, " is larger than ", max_reply_bytes, " bytes"));
  }
  if (code == CURLE_ABORTED_BY_CALLBACK) {
    return absl::UnavailableError(
        absl::StrCat("request to ", url, " abandoned: shutting down"));
  }
  if (code == CURLE_OPERATION_TIMEDOUT) {
    return absl::DeadlineExceededError(
        absl::StrCat("request to ", url, " timed out after ",
                     absl::FormatDuration(timeout)));
  }
  if (code != CURLE_OK) {
    return absl::UnavailableError(absl::StrCat(
        "request to ", url, " failed: ", curl_easy_strerror(code)));
  }
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &response.status_code);
  return response;
}

}  // namespace taaco
