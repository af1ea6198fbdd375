#include "common/llm/openai_client.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "common/util/printable_excerpt.h"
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

// The body of a reply, shortened and made printable for messages.
std::string Excerpt(const std::string& body) { return PrintableExcerpt(body); }

}  // namespace

OpenAiClient::OpenAiClient(OpenAiClientOptions options)
    : options_(std::move(options)),
      rate_(options_.max_requests_per_second,
            std::max(1.0, options_.max_requests_per_second),
            TokenBucket::Clock::now()) {}

void OpenAiClient::Stop() {
  if (!stopping_.exchange(true)) stopped_.Notify();
}

bool OpenAiClient::AwaitRequestSlot() {
  while (!stopping_.load()) {
    if (options_.max_requests_per_second <= 0) return true;
    TokenBucket::Clock::duration wait;
    {
      absl::MutexLock lock(&rate_mutex_);
      wait = rate_.TryTake(1, TokenBucket::Clock::now());
    }
    if (wait == TokenBucket::Clock::duration::zero()) return true;
    if (stopped_.WaitForNotificationWithTimeout(absl::FromChrono(wait))) {
      return false;
    }
  }
  return false;
}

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
    const std::string& path, const std::string& body, size_t max_reply_bytes) {
  thread_local HttpPoster poster;
  const std::string url = JoinUrl(options_.base_url, path);
  std::vector<std::string> headers;
  if (!options_.api_key.empty()) {
    headers.push_back(absl::StrCat("Authorization: Bearer ", options_.api_key));
  }
  const absl::Time start = absl::Now();
  absl::Status last_error;
  const absl::Status stopped =
      absl::UnavailableError("the LLM client is shutting down");
  for (int attempt = 0; attempt < options_.max_attempts; ++attempt) {
    if (!AwaitRequestSlot()) return stopped;
    if (attempt > 0) {
      absl::MutexLock lock(&stats_mutex_);
      ++stats_.retries;
    }
    {
      absl::MutexLock lock(&stats_mutex_);
      ++stats_.requests;
    }
    absl::StatusOr<HttpResponse> response =
        poster.Post(url, headers, body, options_.request_timeout,
                    max_reply_bytes, &stopping_);
    if (stopping_.load()) return stopped;
    absl::Duration wait = Backoff(attempt);
    if (!response.ok()) {
      if (response.status().code() == absl::StatusCode::kResourceExhausted) {
        // An oversized reply is not retried: it would only come again.
        absl::MutexLock lock(&stats_mutex_);
        ++stats_.failures;
        return absl::DataLossError(response.status().message());
      }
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
    if (attempt + 1 < options_.max_attempts &&
        stopped_.WaitForNotificationWithTimeout(wait)) {
      return stopped;
    }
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
  absl::StatusOr<std::string> body = PostWithRetries(
      "/chat/completions", request.dump(), options_.max_reply_bytes);
  if (!body.ok()) return body.status();
  return ParseCompletion(*body);
}

absl::StatusOr<std::string> OpenAiClient::ParseCompletion(
    const std::string& body) {
  // Every access checks the type first: nlohmann throws on a wrong one,
  // and a reply must never end the process.
  const json parsed = json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded() || !parsed.is_object()) {
    return absl::DataLossError(
        absl::StrCat("chat completion is not a JSON object: ", Excerpt(body)));
  }
  const auto choices = parsed.find("choices");
  if (choices == parsed.end() || !choices->is_array() || choices->empty() ||
      !(*choices)[0].is_object()) {
    return absl::DataLossError(
        absl::StrCat("chat completion without choices: ", Excerpt(body)));
  }
  const json& choice = (*choices)[0];
  const auto message = choice.find("message");
  if (message == choice.end() || !message->is_object()) {
    return absl::DataLossError(
        absl::StrCat("chat completion without a message: ", Excerpt(body)));
  }
  const auto content = message->find("content");
  if (content == message->end() || !content->is_string()) {
    return absl::DataLossError(absl::StrCat(
        "chat completion without message content: ", Excerpt(body)));
  }
  return content->get<std::string>();
}

absl::StatusOr<std::vector<std::vector<float>>> OpenAiClient::Embed(
    const std::vector<std::string>& texts) {
  const json request = {{"model", options_.model}, {"input", texts}};
  absl::StatusOr<std::string> body =
      PostWithRetries("/embeddings", request.dump(), options_.max_reply_bytes);
  if (!body.ok()) return body.status();
  return ParseEmbeddings(*body, texts.size());
}

absl::StatusOr<std::vector<std::vector<float>>> OpenAiClient::ParseEmbeddings(
    const std::string& body, size_t count) {
  const json parsed = json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded() || !parsed.is_object()) {
    return absl::DataLossError(absl::StrCat(
        "embeddings answer is not a JSON object: ", Excerpt(body)));
  }
  const auto data = parsed.find("data");
  if (data == parsed.end() || !data->is_array() || data->size() != count) {
    return absl::DataLossError(absl::StrCat("embeddings answer does not hold ",
                                            count,
                                            " vectors: ", Excerpt(body)));
  }
  std::vector<std::vector<float>> vectors(count);
  std::vector<bool> filled(count, false);
  size_t dimension = 0;
  size_t position = 0;
  for (const json& item : *data) {
    if (!item.is_object())
      return absl::DataLossError("malformed embeddings item");
    // "index" is optional (items are then in input order); if present it
    // must name each input once.
    size_t index = position++;
    if (const auto given = item.find("index"); given != item.end()) {
      if (!given->is_number_unsigned()) {
        return absl::DataLossError("embeddings item with a malformed index");
      }
      index = given->get<size_t>();
    }
    const auto embedding = item.find("embedding");
    if (index >= count || filled[index] || embedding == item.end() ||
        !embedding->is_array()) {
      return absl::DataLossError("malformed embeddings item");
    }
    filled[index] = true;
    std::vector<float>& vector = vectors[index];
    vector.reserve(embedding->size());
    for (const json& value : *embedding) {
      if (!value.is_number()) {
        return absl::DataLossError("non-numeric embedding");
      }
      const double number = value.get<double>();
      if (!std::isfinite(number) ||
          std::abs(number) > std::numeric_limits<float>::max()) {
        return absl::DataLossError("non-finite embedding");
      }
      vector.push_back(static_cast<float>(number));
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
