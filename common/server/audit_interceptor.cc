#include "common/server/audit_interceptor.h"

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_replace.h"
#include "common/api/limits.h"
#include "common/auth/access_policy.h"
#include "common/auth/principal.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/message.h"
#include "google/protobuf/wire_format_lite.h"
#include "grpcpp/support/byte_buffer.h"
#include "grpcpp/support/proto_buffer_reader.h"

namespace taaco {
namespace {

using grpc::experimental::InterceptionHookPoints;

// The top-level `user_id` string field of requests of type `request`, if
// it has one.
const google::protobuf::FieldDescriptor* UserIdField(
    const google::protobuf::Descriptor& request) {
  const google::protobuf::FieldDescriptor* field =
      request.FindFieldByName("user_id");
  if (field == nullptr ||
      field->type() != google::protobuf::FieldDescriptor::TYPE_STRING ||
      field->is_repeated()) {
    return nullptr;
  }
  return field;
}

// Its number for the request of `method` ("/package.Service/Method"); 0 if
// it has none.
int UserIdFieldNumber(const char* method) {
  const std::string dotted =
      absl::StrReplaceAll(method + (*method == '/' ? 1 : 0), {{"/", "."}});
  const google::protobuf::MethodDescriptor* found =
      google::protobuf::DescriptorPool::generated_pool()->FindMethodByName(
          dotted);
  if (found == nullptr) return 0;
  const google::protobuf::FieldDescriptor* field =
      UserIdField(*found->input_type());
  return field == nullptr ? 0 : field->number();
}

std::string UserIdOf(const google::protobuf::Message& request) {
  const google::protobuf::FieldDescriptor* field =
      UserIdField(*request.GetDescriptor());
  if (field == nullptr) return "";
  return request.GetReflection()->GetString(request, field);
}

// The same read from a request's bytes (a method whose handler measures
// its request before parsing it: WithRequestSizeLimits), without parsing
// the rest: other fields are skipped, a cost of one step per top-level
// field. As in parsing, the last occurrence counts; bytes that are no
// message give "".
std::string UserIdOf(grpc::ByteBuffer* bytes, int field_number) {
  if (field_number == 0) return "";
  grpc::ProtoBufferReader reader(bytes);
  google::protobuf::io::CodedInputStream input(&reader);
  using google::protobuf::internal::WireFormatLite;
  std::string user_id;
  while (const uint32_t tag = input.ReadTag()) {
    if (WireFormatLite::GetTagFieldNumber(tag) == field_number &&
        WireFormatLite::GetTagWireType(tag) ==
            WireFormatLite::WIRETYPE_LENGTH_DELIMITED) {
      uint32_t length = 0;
      // No legal id is longer; a longer one is refused by the handler.
      if (!input.ReadVarint32(&length) || length > limits::kIdBytes ||
          !input.ReadString(&user_id, static_cast<int>(length))) {
        return "";
      }
    } else if (!WireFormatLite::SkipField(&input, tag)) {
      return "";
    }
  }
  return input.ConsumedEntireMessage() ? user_id : "";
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
      // Every method of the three services is unary. gRPC hands its
      // request over as the address of the generated class, whose first
      // and only base is Message; a method served as streamed unary
      // (WithRequestSizeLimits) receives its bytes.
      if (void* message = methods->GetRecvMessage(); message != nullptr) {
        user_id_ =
            info_->type() ==
                    grpc::experimental::ServerRpcInfo::Type::BIDI_STREAMING
                ? UserIdOf(static_cast<grpc::ByteBuffer*>(message),
                           UserIdFieldNumber(info_->method()))
                : UserIdOf(
                      *static_cast<const google::protobuf::Message*>(message));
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
