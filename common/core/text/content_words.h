#ifndef TAACO_COMMON_CORE_TEXT_CONTENT_WORDS_H_
#define TAACO_COMMON_CORE_TEXT_CONTENT_WORDS_H_

#include <string>
#include <vector>

#include "absl/strings/string_view.h"

namespace taaco {

// The words of a short text that carry its meaning, each reduced to its
// English stem (Snowball): "Vacuuming the bedroom" -> {"vacuum", "bedroom"},
// "vacuum cleaning the living room carpets" -> {"vacuum", "clean", "live",
// "room", "carpet"}. Function words ("the", "of", "up") are dropped; words
// are split at anything but ASCII letters and digits and lower-cased. In
// text order, repeats kept. Thread-safe.
std::vector<std::string> ContentWordStems(absl::string_view text);

// The same words lower-cased, unstemmed: "Vacuuming the bedroom" ->
// {"vacuuming", "bedroom"}.
std::vector<std::string> ContentWords(absl::string_view text);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TEXT_CONTENT_WORDS_H_
