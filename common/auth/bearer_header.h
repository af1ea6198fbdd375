#ifndef TAACO_COMMON_AUTH_BEARER_HEADER_H_
#define TAACO_COMMON_AUTH_BEARER_HEADER_H_

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace taaco {

// The `Bearer` token of an `authorization` header value (gRPC metadata or
// HTTP), or an UNAUTHENTICATED error saying what is wrong with it.
absl::StatusOr<absl::string_view> BearerToken(absl::string_view header);

}  // namespace taaco

#endif  // TAACO_COMMON_AUTH_BEARER_HEADER_H_
