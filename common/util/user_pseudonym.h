#ifndef TAACO_COMMON_UTIL_USER_PSEUDONYM_H_
#define TAACO_COMMON_UTIL_USER_PSEUDONYM_H_

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace taaco {

inline constexpr size_t kMinPseudonymKeyBytes = 16;

// How a user id appears in a log line: by default a keyed pseudonym,
// "u_" and 16 hex digits of HMAC-SHA256(key, id), so that an operator can
// follow one user's events without the logs naming anyone. The key is the
// configured one (services: --log_pseudonym_key_file; the same on every
// replica gives pseudonyms that match across replicas and restarts), else
// one drawn at random per process. Thread-safe.
std::string LoggedUserId(absl::string_view user_id);

// "u_" and 16 hex digits of HMAC-SHA256(key, user_id); "u_?" without a key.
std::string KeyedPseudonym(absl::string_view key, absl::string_view user_id);

// `plain` logs the ids themselves (debugging only); `key` empty draws one
// at random. INVALID_ARGUMENT for a key shorter than kMinPseudonymKeyBytes.
absl::Status ConfigureLoggedUserIds(bool plain, std::string key);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_USER_PSEUDONYM_H_
