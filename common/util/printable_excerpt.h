#ifndef TAACO_COMMON_UTIL_PRINTABLE_EXCERPT_H_
#define TAACO_COMMON_UTIL_PRINTABLE_EXCERPT_H_

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace taaco {

// At most `max_bytes` of `text` for an error message or a log line: valid
// UTF-8 whatever `text` is (a malformed or cut-off sequence becomes '?'),
// control characters shown as '?', "..." when shortened. Messages travel in
// protobuf string fields, which must be valid UTF-8: echoing a byte of a
// hostile reply unchecked would make the whole response unreadable.
std::string PrintableExcerpt(absl::string_view text, size_t max_bytes = 200);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_PRINTABLE_EXCERPT_H_
