#ifndef TAACO_COMMON_SERVER_CALL_AUTHORIZER_H_
#define TAACO_COMMON_SERVER_CALL_AUTHORIZER_H_

#include <memory>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "common/auth/token_verifier.h"
#include "grpcpp/server_context.h"

namespace taaco {

// The whole role matrix (auth::Authorize) for one call, applied by the
// handler, which alone knows the request's user_id. The principal is
// re-derived from the call's own `authorization` header rather than read
// from the AuthContext: gRPC hands the token check the connection's
// AuthContext, shared by every call multiplexed on it, so a principal
// stored there could be read by another caller's call. Verification is a
// cache hit after TokenAuthProcessor has seen the token. Thread-safe.
class CallAuthorizer {
 public:
  explicit CallAuthorizer(std::shared_ptr<auth::TokenVerifier> verifier)
      : verifier_(std::move(verifier)) {}

  // OK if the call's token is valid and its role may call `method` (its
  // full name) for `user_id` (empty if it names no user); UNAUTHENTICATED
  // or PERMISSION_DENIED saying why not.
  // With `caller`, the verified principal is returned there too.
  absl::Status Authorize(const grpc::ServerContextBase& context,
                         absl::string_view method, absl::string_view user_id,
                         auth::Principal* caller = nullptr) const;

  // The principal of the call's token; UNAUTHENTICATED if it has none
  // valid.
  absl::StatusOr<auth::Principal> Identify(
      const grpc::ServerContextBase& context) const;

 private:
  const std::shared_ptr<auth::TokenVerifier> verifier_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_CALL_AUTHORIZER_H_
