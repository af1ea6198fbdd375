#include "common/auth/bearer_header.h"

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"

namespace taaco {

absl::StatusOr<absl::string_view> BearerToken(absl::string_view header) {
  if (header.empty()) {
    return absl::UnauthenticatedError(
        "bearer token: missing (send authorization: Bearer <token>)");
  }
  constexpr absl::string_view kScheme = "bearer ";
  if (!absl::StartsWithIgnoreCase(header, kScheme)) {
    return absl::UnauthenticatedError(
        "bearer token: the authorization header is not 'Bearer <token>'");
  }
  return absl::StripAsciiWhitespace(header.substr(kScheme.size()));
}

}  // namespace taaco
