#include "common/util/structured_log.h"

#include <cstdio>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/util/token_bucket.h"

namespace taaco {
namespace {

absl::Mutex log_mutex;

// Warnings and errors of one event: a burst, then one line a second; the
// next line written says how many were left out. A dependency that is down
// makes every queued user fail alike, and the log must stay readable (and
// the disk unfilled).
constexpr double kRepeatsPerSecond = 1;
constexpr double kRepeatBurst = 20;

KeyedTokenBuckets& RepeatBudget() {
  static auto* budget =
      new KeyedTokenBuckets(kRepeatsPerSecond, kRepeatBurst, 1024);
  return *budget;
}

absl::flat_hash_map<std::string, int64_t>& Suppressed()
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(log_mutex) {
  static auto* suppressed = new absl::flat_hash_map<std::string, int64_t>;
  return *suppressed;
}

absl::string_view LevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kError:
      return "error";
  }
  return "info";
}

}  // namespace

std::string JsonEscape(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += absl::StrFormat("\\u%04x", static_cast<unsigned char>(c));
        } else {
          out += c;
        }
    }
  }
  return out;
}

void Log(LogLevel level, absl::string_view event,
         std::initializer_list<LogField> fields) {
  const bool limited = level != LogLevel::kInfo;
  if (limited && RepeatBudget().TryTake(event, 1) !=
                     TokenBucket::Clock::duration::zero()) {
    absl::MutexLock lock(&log_mutex);
    ++Suppressed()[event];
    return;
  }
  std::string line =
      absl::StrFormat(R"({"ts":"%s","level":"%s","event":"%s")",
                      absl::FormatTime("%Y-%m-%dT%H:%M:%E3SZ", absl::Now(),
                                       absl::UTCTimeZone()),
                      LevelName(level), JsonEscape(event));
  for (const auto& [key, value] : fields) {
    absl::StrAppend(&line, ",\"", JsonEscape(key), "\":\"", JsonEscape(value),
                    "\"");
  }
  absl::MutexLock lock(&log_mutex);
  if (limited) {
    if (auto it = Suppressed().find(event); it != Suppressed().end()) {
      absl::StrAppend(&line, ",\"suppressed\":\"", it->second, "\"");
      Suppressed().erase(it);
    }
  }
  line += "}\n";
  std::fputs(line.c_str(), stderr);
  std::fflush(stderr);
}

}  // namespace taaco
