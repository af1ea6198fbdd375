#include "common/server/token_auth_processor.h"

#include <string>

#include "common/auth/access_policy.h"
#include "common/auth/principal.h"
#include "common/server/call_authorizer.h"
#include "grpcpp/security/auth_context.h"

namespace taaco {
namespace {

absl::string_view Find(const grpc::AuthMetadataProcessor::InputMetadata& map,
                       absl::string_view key) {
  const auto it = map.find(grpc::string_ref(key.data(), key.size()));
  if (it == map.end()) return {};
  return absl::string_view(it->second.data(), it->second.size());
}

}  // namespace

grpc::Status TokenAuthProcessor::Process(
    const InputMetadata& auth_metadata, grpc::AuthContext* context,
    OutputMetadata* /*consumed_auth_metadata*/,
    OutputMetadata* /*response_metadata*/) {
  const absl::string_view method = Find(auth_metadata, ":path");
  if (auth::IsPublicMethod(method)) return grpc::Status::OK;
  absl::StatusOr<absl::string_view> token =
      BearerToken(Find(auth_metadata, "authorization"));
  if (!token.ok()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        std::string(token.status().message()));
  }
  absl::StatusOr<auth::Principal> principal = verifier_->Verify(*token);
  if (!principal.ok()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        std::string(principal.status().message()));
  }
  if (principal->role == auth::Role::kService && services_need_certificate_ &&
      context->FindPropertyValues("x509_pem_cert").empty()) {
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                        "a service token needs the service's client "
                        "certificate on the connection");
  }
  // The role half of the matrix here, so a robot's token never reaches a
  // handler it may not call; the user half needs the request.
  if (absl::Status allowed = auth::AuthorizeRole(*principal, method);
      !allowed.ok()) {
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                        std::string(allowed.message()));
  }
  return grpc::Status::OK;
}

}  // namespace taaco
