#ifndef TAACO_COMMON_API_REQUEST_VALIDATION_H_
#define TAACO_COMMON_API_REQUEST_VALIDATION_H_

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace taaco {

inline constexpr size_t kMaxIdBytes = 256;

// Checks a user, request or record id the same way in every service:
// non-empty, at most kMaxIdBytes, no control characters. The error is
// INVALID_ARGUMENT and starts with `field`.
absl::Status ValidateId(const std::string& id, absl::string_view field);

}  // namespace taaco

#endif  // TAACO_COMMON_API_REQUEST_VALIDATION_H_
