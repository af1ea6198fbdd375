#ifndef TAACO_COMMON_UTIL_RANDOM_ID_H_
#define TAACO_COMMON_UTIL_RANDOM_ID_H_

#include <string>

#include "absl/strings/string_view.h"

namespace taaco {

// `prefix` and 128 random bits in hex (from the OS's generator), e.g.
// "dec_3f9c...": unique across replicas without coordination, and not
// guessable from other ids.
std::string RandomId(absl::string_view prefix);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_RANDOM_ID_H_
