#ifndef TAACO_COMMON_SERVER_AUTHORIZED_SERVICE_H_
#define TAACO_COMMON_SERVER_AUTHORIZED_SERVICE_H_

#include <memory>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "common/server/call_authorizer.h"
#include "grpcpp/server_context.h"

namespace taaco {

// A service whose handlers apply the role matrix. ServiceHost hands it the
// port's CallAuthorizer before serving; without one (a plaintext loopback
// port, or handlers driven in-process by a fuzzer) every call is allowed,
// as nothing on such a port could name its caller anyway.
class AuthorizedService {
 public:
  virtual ~AuthorizedService() = default;

  // Called once, before the server starts.
  void set_call_authorizer(std::shared_ptr<const CallAuthorizer> authorizer) {
    authorizer_ = std::move(authorizer);
  }

 protected:
  // The first thing every handler does; see CallAuthorizer::Authorize.
  // With `caller`, who is calling is returned there (left as it is on a
  // port without tokens).
  absl::Status AuthorizeCall(const grpc::ServerContextBase& context,
                             absl::string_view method,
                             absl::string_view user_id,
                             auth::Principal* caller = nullptr) const {
    if (authorizer_ == nullptr) return absl::OkStatus();
    return authorizer_->Authorize(context, method, user_id, caller);
  }

 private:
  std::shared_ptr<const CallAuthorizer> authorizer_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_AUTHORIZED_SERVICE_H_
