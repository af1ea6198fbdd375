#include "common/server/audit_interceptor.h"

#include <string>

#include "absl/status/status.h"
#include "common/auth/access_policy.h"
#include "common/auth/principal.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/message.h"

namespace taaco {
namespace {

using grpc::experimental::InterceptionHookPoints;

// The request's top-level `user_id` string field, if it has one.
std::string UserIdOf(const google::protobuf::Message& request) {
  const google::protobuf::FieldDescriptor* field =
      request.GetDescriptor()->FindFieldByName("user_id");
  if (field == nullptr ||
      field->type() != google::protobuf::FieldDescriptor::TYPE_STRING ||
      field->is_repeated()) {
    return "";
  }
  return request.GetReflection()->GetString(request, field);
}

class AuditInterceptor : public grpc::experimental::Interceptor {
 public:
  AuditInterceptor(grpc::experimental::ServerRpcInfo* info, AuditLog* log,
                   const CallAuthorizer* authorizer)
      : info_(info),
        log_(log),
        authorizer_(authorizer),
        // Only the three services' own methods: the health service, for
        // one, receives raw bytes, not a Message.
        ours_(auth::FindRule(info->method()) != nullptr) {}

  void Intercept(
      grpc::experimental::InterceptorBatchMethods* methods) override {
    if (!ours_) {
      methods->Proceed();
      return;
    }
    if (methods->QueryInterceptionHookPoint(
            InterceptionHookPoints::POST_RECV_MESSAGE)) {
      // Every method of the three services takes a protobuf message, which
      // gRPC hands over as the address of the generated class, whose first
      // and only base is Message.
      if (void* message = methods->GetRecvMessage(); message != nullptr) {
        user_id_ =
            UserIdOf(*static_cast<const google::protobuf::Message*>(message));
      }
    }
    if (methods->QueryInterceptionHookPoint(
            InterceptionHookPoints::PRE_SEND_STATUS)) {
      Finish(methods->GetSendStatus());
    }
    methods->Proceed();
  }

 private:
  void Finish(const grpc::Status& status) {
    const char* method = info_->method();
    AuditEntry entry;
    entry.method = method;
    entry.user_ref = log_->UserRef(user_id_);
    // gRPC's codes are absl's, and so are their names.
    entry.outcome = absl::StatusCodeToString(
        static_cast<absl::StatusCode>(status.error_code()));
    if (entry.outcome.empty()) entry.outcome = "UNKNOWN";
    if (authorizer_ != nullptr) {
      absl::StatusOr<auth::Principal> caller =
          authorizer_->Identify(*info_->server_context());
      if (!caller.ok()) return;  // nameless: not recorded
      if (!auth::IsAudited(method, &caller->role)) return;
      entry.caller_subject = caller->subject;
      entry.caller_role = std::string(auth::RoleName(caller->role));
    } else if (!auth::IsAudited(method, nullptr)) {
      return;
    }
    log_->Record(std::move(entry));
  }

  grpc::experimental::ServerRpcInfo* const info_;
  AuditLog* const log_;
  const CallAuthorizer* const authorizer_;
  const bool ours_;
  std::string user_id_;
};

}  // namespace

grpc::experimental::Interceptor*
AuditInterceptorFactory::CreateServerInterceptor(
    grpc::experimental::ServerRpcInfo* info) {
  return new AuditInterceptor(info, log_, authorizer_.get());
}

}  // namespace taaco
