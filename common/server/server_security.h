#ifndef TAACO_COMMON_SERVER_SERVER_SECURITY_H_
#define TAACO_COMMON_SERVER_SERVER_SECURITY_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/auth/token_verifier.h"
#include "common/server/call_authorizer.h"
#include "grpcpp/security/server_credentials.h"

namespace taaco {

// How a service accepts calls: TLS, client certificates, bearer tokens.
// Files are PEM.
struct ServerSecurityOptions {
  std::string tls_cert;       // the server's certificate chain
  std::string tls_key;        // its private key
  std::string tls_client_ca;  // clients' certificates are verified against
                              // this CA (mutual TLS)
  // With tls_client_ca: true requires a client certificate of every
  // caller; false verifies one when presented and requires it only of
  // service tokens (robots and caregiver apps then need only a token).
  bool require_client_certificate = true;
  std::string auth_public_key;  // every call but health needs a token
                                // signed by its private half
  std::string auth_revoked;     // revoked token ids, one per line
  // Permits listening beyond loopback without TLS and tokens.
  bool allow_insecure = false;
};

// The options from this binary's --tls_cert, --tls_key, --tls_client_ca,
// --tls_client_auth, --auth_public_key, --auth_revoked and
// --allow_insecure flags; INVALID_ARGUMENT for a --tls_client_auth other
// than require or optional.
absl::StatusOr<ServerSecurityOptions> ServerSecurityOptionsFromFlags();

// The server side of a listening port: credentials with the token check
// (TokenAuthProcessor) attached. Refuses configurations that would expose
// a person's data: a non-loopback address without both TLS and tokens
// (unless allow_insecure), tokens without TLS (they would travel in the
// clear), a key without a certificate, files that are not what they say.
class ServerSecurity {
 public:
  static absl::StatusOr<std::unique_ptr<ServerSecurity>> Create(
      const ServerSecurityOptions& options, const std::string& listen);

  std::shared_ptr<grpc::ServerCredentials> credentials() const {
    return credentials_;
  }
  // The handlers' half of the token check; null when tokens are off.
  std::shared_ptr<const CallAuthorizer> call_authorizer() const {
    return call_authorizer_;
  }
  // For the start-up log: "tls+client-certificates+tokens", "plaintext"...
  const std::string& description() const { return description_; }

 private:
  ServerSecurity() = default;

  std::shared_ptr<grpc::ServerCredentials> credentials_;
  std::shared_ptr<const CallAuthorizer> call_authorizer_;
  std::string description_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_SERVER_SECURITY_H_
