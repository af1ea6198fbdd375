#include "common/llm/openai_client.h"

#include <algorithm>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "nlohmann/json.hpp"

namespace taaco {
namespace {

using json = nlohmann::json;

bool Retryable(long status_code) {
  return status_code == 408 || status_code == 429 || status_code >= 500;
}

std::string JoinUrl(const std::string& base, const std::string& path) {
  absl::string_view trimmed = base;
  while (absl::ConsumeSuffix(&trimmed, "/")) {
  }
  return absl::StrCat(trimmed, path);
}

// The body of an error response, shortened for messages.
std::string Excerpt(const std::string& body) {
  return body.size() <= 200 ? body : body.substr(0, 200) + "...";
}

}  // namespace

OpenAiClient::OpenAiClient(OpenAiClientOptions options)
    : options_(std::move(options)) {}

absl::Duration OpenAiClient::Backoff(int attempt) {
  // splitmix64 step: cheap, lock-free jitter shared across threads.
  uint64_t z =
      jitter_state_.fetch_add(0x9e3779b97f4a7c15ULL) + 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  const double unit =
      static_cast<double>(z >> 11) / static_cast<double>(1ULL << 53);
  const absl::Duration cap =
      std::min(options_.max_backoff,
               options_.initial_backoff * (1 << std::min(attempt, 20)));
  // Full jitter, floored at a tenth so retries never hammer back instantly.
  return cap * (0.1 + 0.9 * unit);
}

absl::StatusOr<std::string> OpenAiClient::PostWithRetries(
    const std::string& path, const std::string& body) {
  thread_local HttpPoster poster;
  const std::string url = JoinUrl(options_.base_url, path);
  std::vector<std::string> headers;
  if (!options_.api_key.empty()) {
    headers.push_back(absl::StrCat("Authorization: Bearer ", options_.api_key));
  }
  const absl::Time start = absl::Now();
  absl::Status last_error;
  for (int attempt = 0; attempt < options_.max_attempts; ++attempt) {
    if (attempt > 0) {
      absl::MutexLock lock(&stats_mutex_);
      ++stats_.retries;
    }
    {
      absl::MutexLock lock(&stats_mutex_);
      ++stats_.requests;
    }
    absl::StatusOr<HttpResponse> response =
        poster.Post(url, headers, body, options_.request_timeout);
    absl::Duration wait = Backoff(attempt);
    if (!response.ok()) {
      last_error = response.status();
    } else if (response->status_code >= 200 && response->status_code < 300) {
      absl::MutexLock lock(&stats_mutex_);
      ++stats_.successes;
      stats_.total_latency_ms +=
          absl::ToDoubleMilliseconds(absl::Now() - start);
      return std::move(response->body);
    } else {
      const std::string message =
          absl::StrCat(url, " answered HTTP ", response->status_code, ": ",
                       Excerpt(response->body));
      if (!Retryable(response->status_code)) {
        absl::MutexLock lock(&stats_mutex_);
        ++stats_.failures;
        return response->status_code == 401 || response->status_code == 403
                   ? absl::PermissionDeniedError(message)
                   : absl::InvalidArgumentError(message);
      }
      last_error = response->status_code == 429
                       ? absl::ResourceExhaustedError(message)
                       : absl::UnavailableError(message);
      if (response->retry_after_seconds.has_value()) {
        wait = std::min(options_.max_retry_after,
                        absl::Seconds(*response->retry_after_seconds));
      }
    }
    if (attempt + 1 < options_.max_attempts) absl::SleepFor(wait);
  }
  absl::MutexLock lock(&stats_mutex_);
  ++stats_.failures;
  return absl::Status(last_error.code(),
                      absl::StrCat("gave up after ", options_.max_attempts,
                                   " attempts: ", last_error.message()));
}

absl::StatusOr<std::string> OpenAiClient::Complete(
    const std::string& user_message, int max_tokens) {
  const json request = {
      {"model", options_.model},
      {"messages",
       json::array({{{"role", "user"}, {"content", user_message}}})},
      {"temperature", 0},
      {"max_tokens", max_tokens},
  };
  absl::StatusOr<std::string> body =
      PostWithRetries("/chat/completions", request.dump());
  if (!body.ok()) return body.status();
  const json parsed = json::parse(body->begin(), body->end(), nullptr, false);
  if (parsed.is_discarded() || !parsed.contains("choices") ||
      !parsed["choices"].is_array() || parsed["choices"].empty()) {
    return absl::DataLossError(
        absl::StrCat("chat completion without choices: ", Excerpt(*body)));
  }
  const json& message = parsed["choices"][0].value("message", json::object());
  if (!message.contains("content") || !message["content"].is_string()) {
    return absl::DataLossError(absl::StrCat(
        "chat completion without message content: ", Excerpt(*body)));
  }
  return message["content"].get<std::string>();
}

absl::StatusOr<std::vector<std::vector<float>>> OpenAiClient::Embed(
    const std::vector<std::string>& texts) {
  const json request = {{"model", options_.model}, {"input", texts}};
  absl::StatusOr<std::string> body =
      PostWithRetries("/embeddings", request.dump());
  if (!body.ok()) return body.status();
  const json parsed = json::parse(body->begin(), body->end(), nullptr, false);
  if (parsed.is_discarded() || !parsed.contains("data") ||
      !parsed["data"].is_array() || parsed["data"].size() != texts.size()) {
    return absl::DataLossError(absl::StrCat("embeddings answer does not hold ",
                                            texts.size(),
                                            " vectors: ", Excerpt(*body)));
  }
  std::vector<std::vector<float>> vectors(texts.size());
  size_t dimension = 0;
  for (const json& item : parsed["data"]) {
    const size_t index = item.value("index", static_cast<size_t>(0));
    if (index >= texts.size() || !item.contains("embedding") ||
        !item["embedding"].is_array()) {
      return absl::DataLossError("malformed embeddings item");
    }
    std::vector<float>& vector = vectors[index];
    for (const json& value : item["embedding"]) {
      if (!value.is_number())
        return absl::DataLossError("non-numeric embedding");
      vector.push_back(value.get<float>());
    }
    if (dimension == 0) dimension = vector.size();
    if (vector.empty() || vector.size() != dimension) {
      return absl::DataLossError("embeddings of inconsistent width");
    }
  }
  return vectors;
}

OpenAiClientStats OpenAiClient::stats() const {
  absl::MutexLock lock(&stats_mutex_);
  return stats_;
}

}  // namespace taaco
