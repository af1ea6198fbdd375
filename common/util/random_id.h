#ifndef TAACO_COMMON_UTIL_RANDOM_ID_H_
#define TAACO_COMMON_UTIL_RANDOM_ID_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/strings/string_view.h"

namespace taaco {

// `prefix` and 128 random bits in hex (from the OS's generator), e.g.
// "dec_3f9c...": unique across replicas without coordination, and not
// guessable from other ids.
std::string RandomId(absl::string_view prefix);

// `prefix`, the time in 12 hex digits of Unix milliseconds and 64 random
// bits in hex (not for secrets): ids that sort by time, so that an index of
// them grows at its end (cheap inserts) while staying unique across replicas.
std::string TimeOrderedId(absl::string_view prefix, int64_t unix_ms);
// The same, written over `id` (whose buffer is reused).
void AssignTimeOrderedId(absl::string_view prefix, int64_t unix_ms,
                         std::string& id);
// The time a TimeOrderedId with `prefix` was made for; nullopt for any other
// string.
std::optional<int64_t> TimeOfOrderedId(absl::string_view prefix,
                                       absl::string_view id);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_RANDOM_ID_H_
