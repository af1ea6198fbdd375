#ifndef TAACO_COMMON_CLIENT_BEARER_TOKEN_CREDENTIALS_H_
#define TAACO_COMMON_CLIENT_BEARER_TOKEN_CREDENTIALS_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/security/credentials.h"

namespace taaco {

// Call credentials that send `authorization: Bearer <token>`, the token
// read from `token_file` and read again when the file changes (looked at
// once a second), so that an operator can rotate a service's token
// without restarting it. Surrounding whitespace is dropped.
// INVALID_ARGUMENT now if the file cannot be read or holds no token.
absl::StatusOr<std::shared_ptr<grpc::CallCredentials>>
BearerTokenFileCredentials(const std::string& token_file);

// The same for a token given directly (a tool's --token).
std::shared_ptr<grpc::CallCredentials> BearerTokenCredentials(
    const std::string& token);

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_BEARER_TOKEN_CREDENTIALS_H_
