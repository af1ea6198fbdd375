#ifndef TAACO_COMMON_AUTH_TOKEN_INSPECTION_H_
#define TAACO_COMMON_AUTH_TOKEN_INSPECTION_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace taaco::auth {

// The `jti` claim of a JWT, read WITHOUT checking its signature: for
// revoking a token (listing an id as revoked is harmless whoever made the
// token), never for trusting one. INVALID_ARGUMENT if it is not a JWT
// with a string jti.
absl::StatusOr<std::string> UnverifiedTokenId(absl::string_view token);

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_TOKEN_INSPECTION_H_
