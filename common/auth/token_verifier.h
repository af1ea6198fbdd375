#ifndef TAACO_COMMON_AUTH_TOKEN_VERIFIER_H_
#define TAACO_COMMON_AUTH_TOKEN_VERIFIER_H_

#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/auth/principal.h"
#include "common/auth/revocation_list.h"
#include "common/util/lru_map.h"
#include "common/util/monotonic_clock.h"

namespace taaco::auth {

// Checks bearer tokens: a JWT signed with ES256 by the key whose public
// half is given, with a known role, a subject, an expiry in the future and
// an id that is not revoked. Any other algorithm is refused (a token
// "signed" with HS256 and the public key as secret, or with "none", must
// not pass). A verified token is kept until it expires, so a robot's calls
// after the first cost a hash lookup, not a signature check; the
// revocation list is consulted on every call. Thread-safe.
class TokenVerifier {
 public:
  // Longer than any token taaco-admin issues; longer ones are refused
  // unparsed.
  static constexpr size_t kMaxTokenBytes = 4096;
  // The longest a token may live (exp - iat), as taaco-admin issues them.
  static constexpr absl::Duration kMaxLifetime = absl::Hours(24 * 366);
  // How far an issuer's clock may run ahead of ours.
  static constexpr absl::Duration kClockSkew = absl::Seconds(60);

  // INVALID_ARGUMENT if `public_key_pem` is not a PEM P-256 public key.
  static absl::StatusOr<std::unique_ptr<TokenVerifier>> Create(
      std::string public_key_pem, std::string revocation_file,
      const MonotonicClock& clock = MonotonicClock::Real());

  // The principal, or UNAUTHENTICATED saying why not (never the token).
  absl::StatusOr<Principal> Verify(absl::string_view token);

 private:
  TokenVerifier(std::string public_key_pem, std::string revocation_file,
                const MonotonicClock& clock)
      : public_key_pem_(std::move(public_key_pem)),
        revocations_(std::move(revocation_file), clock) {}
  absl::StatusOr<Principal> Decode(const std::string& token) const;

  const std::string public_key_pem_;
  RevocationList revocations_;
  absl::Mutex mutex_;
  LruMap<std::string, Principal> verified_ ABSL_GUARDED_BY(mutex_){65536};
};

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_TOKEN_VERIFIER_H_
