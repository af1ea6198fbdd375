#ifndef TAACO_COMMON_SERVER_AUDIT_INTERCEPTOR_H_
#define TAACO_COMMON_SERVER_AUDIT_INTERCEPTOR_H_

#include <memory>

#include "common/audit/audit_log.h"
#include "common/server/call_authorizer.h"
#include "grpcpp/support/server_interceptor.h"

namespace taaco {

// Records audited calls (auth::IsAudited) in the service's audit log when
// they end: the method, the caller's subject and role from its token, the
// request's user_id, the status code. One place for every RPC, so that a
// new method cannot be forgotten. Calls without a valid token are not
// recorded: nothing names who made them, and anyone could flood the log
// with them (the RPC metrics count them).
class AuditInterceptorFactory
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  // `authorizer` null: a port without tokens (callers have no name).
  AuditInterceptorFactory(AuditLog* log,
                          std::shared_ptr<const CallAuthorizer> authorizer)
      : log_(log), authorizer_(std::move(authorizer)) {}

  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override;

 private:
  AuditLog* const log_;
  const std::shared_ptr<const CallAuthorizer> authorizer_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_AUDIT_INTERCEPTOR_H_
