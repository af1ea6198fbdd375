#include "common/server/call_authorizer.h"

#include "common/auth/access_policy.h"
#include "common/auth/bearer_header.h"
#include "common/util/status_macros.h"

namespace taaco {

absl::StatusOr<auth::Principal> CallAuthorizer::Identify(
    const grpc::ServerContextBase& context) const {
  const auto& metadata = context.client_metadata();
  const auto header = metadata.find("authorization");
  absl::StatusOr<absl::string_view> token = BearerToken(
      header == metadata.end()
          ? absl::string_view()
          : absl::string_view(header->second.data(), header->second.size()));
  if (!token.ok()) return token.status();
  return verifier_->Verify(*token);
}

absl::Status CallAuthorizer::Authorize(const grpc::ServerContextBase& context,
                                       absl::string_view method,
                                       absl::string_view user_id,
                                       auth::Principal* caller) const {
  absl::StatusOr<auth::Principal> principal = Identify(context);
  if (!principal.ok()) return principal.status();
  RETURN_IF_ERROR(auth::Authorize(*principal, method, user_id));
  if (caller != nullptr) *caller = *std::move(principal);
  return absl::OkStatus();
}

}  // namespace taaco
