#ifndef TAACO_COMMON_SERVER_TOKEN_AUTH_PROCESSOR_H_
#define TAACO_COMMON_SERVER_TOKEN_AUTH_PROCESSOR_H_

#include <memory>

#include "common/auth/token_verifier.h"
#include "grpcpp/security/auth_metadata_processor.h"

namespace taaco {

// The token check of a TLS port, run by gRPC once per call before any
// handler: the standard health service passes without a token; every
// other method needs `authorization: Bearer <token>` that the verifier
// accepts (else UNAUTHENTICATED) and whose role may call the method
// (else PERMISSION_DENIED). It only gates: the AuthContext it is given
// belongs to the connection, shared by every call on it, so nothing
// per-call is stored there; the handlers re-derive the principal from the
// header and apply the per-user half of the matrix (CallAuthorizer).
// Non-blocking: a cached token costs a hash lookup.
class TokenAuthProcessor : public grpc::AuthMetadataProcessor {
 public:
  // With `services_need_certificate`, a service token is accepted only on
  // a connection whose verified client certificate was issued to the
  // token's subject (its common name or a subject alternative name), so
  // that a leaked service token, alone or with another party's
  // certificate, does not open the inter-service methods.
  TokenAuthProcessor(std::shared_ptr<auth::TokenVerifier> verifier,
                     bool services_need_certificate)
      : verifier_(std::move(verifier)),
        services_need_certificate_(services_need_certificate) {}

  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& auth_metadata,
                       grpc::AuthContext* context,
                       OutputMetadata* consumed_auth_metadata,
                       OutputMetadata* response_metadata) override;

 private:
  const std::shared_ptr<auth::TokenVerifier> verifier_;
  const bool services_need_certificate_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_TOKEN_AUTH_PROCESSOR_H_
