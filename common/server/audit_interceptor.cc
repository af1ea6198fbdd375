#include "common/server/audit_interceptor.h"

#include <string>

#include "common/auth/access_policy.h"
#include "common/auth/principal.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/message.h"

namespace taaco {
namespace {

using grpc::experimental::InterceptionHookPoints;

// gRPC's code names, as the audit log stores them.
const char* CodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    case grpc::StatusCode::UNKNOWN:
      return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED:
      return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL:
      return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS:
      return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    default:
      return "UNKNOWN";
  }
}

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
    entry.outcome = CodeName(status.error_code());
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
