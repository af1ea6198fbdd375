#include "common/server/token_auth_processor.h"

#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/auth/access_policy.h"
#include "common/auth/bearer_header.h"
#include "common/auth/principal.h"
#include "common/server/call_authorizer.h"
#include "grpc/grpc_security_constants.h"
#include "grpcpp/security/auth_context.h"

namespace taaco {
namespace {

absl::string_view Find(const grpc::AuthMetadataProcessor::InputMetadata& map,
                       absl::string_view key) {
  const auto it = map.find(grpc::string_ref(key.data(), key.size()));
  if (it == map.end()) return {};
  return absl::string_view(it->second.data(), it->second.size());
}

// A service token acts only on a connection whose verified client
// certificate was issued to that service: its subject must be the
// certificate's common name or one of its subject alternative names, so
// that one service's leaked token is no use with another's certificate.
absl::Status CheckServiceCertificate(const auth::Principal& principal,
                                     const grpc::AuthContext& context) {
  if (context.FindPropertyValues(GRPC_X509_PEM_CERT_PROPERTY_NAME).empty()) {
    return absl::PermissionDeniedError(
        "a service token needs the service's client certificate on the "
        "connection");
  }
  std::vector<std::string> names;
  for (const char* property :
       {GRPC_X509_CN_PROPERTY_NAME, GRPC_X509_SAN_PROPERTY_NAME}) {
    for (const grpc::string_ref& name : context.FindPropertyValues(property)) {
      if (absl::string_view(name.data(), name.size()) == principal.subject) {
        return absl::OkStatus();
      }
      names.emplace_back(name.data(), name.size());
    }
  }
  // Service names and certificate names are deployment facts, not
  // anyone's data: saying them helps an operator fix a misissued pair.
  return absl::PermissionDeniedError(absl::StrCat(
      "a service token for \"", principal.subject,
      "\" needs a client certificate issued to that service (its common "
      "name or a subject alternative name); this connection's certificate "
      "names ",
      names.empty()
          ? "nothing"
          : absl::StrCat("\"", absl::StrJoin(names, "\", \""), "\"")));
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
  if (principal->role == auth::Role::kService && services_need_certificate_) {
    if (absl::Status bound = CheckServiceCertificate(*principal, *context);
        !bound.ok()) {
      return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                          std::string(bound.message()));
    }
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
