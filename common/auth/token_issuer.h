#ifndef TAACO_COMMON_AUTH_TOKEN_ISSUER_H_
#define TAACO_COMMON_AUTH_TOKEN_ISSUER_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/auth/principal.h"

namespace taaco::auth {

// An ES256 key pair as PEM (P-256): the services hold only the public one.
struct KeyPair {
  std::string private_pem;
  std::string public_pem;
};
absl::StatusOr<KeyPair> GenerateKeyPair();

// A JWT (RFC 7519) for `principal`, signed with ES256 by `private_pem`:
// claims sub, role, users (robots and caregivers), jti (random when
// principal.token_id is empty), iat and exp (now + `lifetime`).
absl::StatusOr<std::string> IssueToken(const std::string& private_pem,
                                       const Principal& principal,
                                       absl::Duration lifetime);

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_TOKEN_ISSUER_H_
