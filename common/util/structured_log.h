#ifndef TAACO_COMMON_UTIL_STRUCTURED_LOG_H_
#define TAACO_COMMON_UTIL_STRUCTURED_LOG_H_

#include <initializer_list>
#include <string>
#include <utility>

#include "absl/strings/string_view.h"

namespace taaco {

enum class LogLevel { kInfo, kWarning, kError };

// One field of a log line: a key and its already-formatted value.
using LogField = std::pair<absl::string_view, std::string>;

// Writes one JSON object per line to stderr, e.g.
// {"ts":"2026-12-13T20:00:00Z","level":"info","event":"listening",...}.
// Operators grep and parse these, so every line is a complete JSON object.
// Warnings and errors are limited per event (a burst of 20, then one a
// second); the next line of the event says how many were left out
// ("suppressed"). Info lines are never dropped.
void Log(LogLevel level, absl::string_view event,
         std::initializer_list<LogField> fields = {});

// Escapes a string for inclusion inside a JSON string literal.
std::string JsonEscape(absl::string_view text);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_STRUCTURED_LOG_H_
