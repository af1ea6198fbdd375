#include "tools/grpc_call/reflection_client.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "google/protobuf/util/json_util.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/support/byte_buffer.h"

namespace taaco {
namespace {

namespace reflection = grpc::reflection::v1alpha;

absl::Status FromGrpc(const grpc::Status& status) {
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      status.error_message());
}

}  // namespace

absl::StatusOr<std::vector<grpc::reflection::v1alpha::ServerReflectionResponse>>
ReflectionClient::Ask(const reflection::ServerReflectionRequest& request) {
  auto stub = reflection::ServerReflection::NewStub(channel_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::seconds(10));
  auto stream = stub->ServerReflectionInfo(&context);
  stream->Write(request);
  stream->WritesDone();
  std::vector<reflection::ServerReflectionResponse> responses;
  reflection::ServerReflectionResponse response;
  while (stream->Read(&response)) responses.push_back(response);
  if (grpc::Status status = stream->Finish(); !status.ok()) {
    return FromGrpc(status);
  }
  return responses;
}

absl::StatusOr<std::vector<std::string>> ReflectionClient::ListServices() {
  reflection::ServerReflectionRequest request;
  request.set_list_services("");
  absl::StatusOr<std::vector<reflection::ServerReflectionResponse>> responses =
      Ask(request);
  if (!responses.ok()) return responses.status();
  std::vector<std::string> services;
  for (const reflection::ServerReflectionResponse& response : *responses) {
    for (const auto& service : response.list_services_response().service()) {
      services.push_back(service.name());
    }
  }
  return services;
}

absl::Status ReflectionClient::LoadSymbol(const std::string& symbol) {
  // Ask the database, not the pool: the pool remembers failed lookups.
  google::protobuf::FileDescriptorProto known;
  if (database_.FindFileContainingSymbol(symbol, &known))
    return absl::OkStatus();
  reflection::ServerReflectionRequest request;
  request.set_file_containing_symbol(symbol);
  absl::StatusOr<std::vector<reflection::ServerReflectionResponse>> responses =
      Ask(request);
  if (!responses.ok()) return responses.status();
  for (const reflection::ServerReflectionResponse& response : *responses) {
    if (response.has_error_response()) {
      return absl::NotFoundError(absl::StrCat(
          symbol, ": ", response.error_response().error_message()));
    }
    // The server sends the file and everything it imports.
    for (const std::string& bytes :
         response.file_descriptor_response().file_descriptor_proto()) {
      google::protobuf::FileDescriptorProto file;
      if (!file.ParseFromString(bytes))
        return absl::DataLossError("bad descriptor");
      google::protobuf::FileDescriptorProto existing;
      if (!database_.FindFileByName(file.name(), &existing))
        database_.Add(file);
    }
  }
  if (!database_.FindFileContainingSymbol(symbol, &known)) {
    return absl::NotFoundError(
        absl::StrCat("the server does not describe ", symbol));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> ReflectionClient::DescribeService(
    const std::string& service) {
  if (absl::Status status = LoadSymbol(service); !status.ok()) return status;
  const google::protobuf::ServiceDescriptor* descriptor =
      pool_.FindServiceByName(service);
  if (descriptor == nullptr)
    return absl::NotFoundError(service + " is not a service");
  std::vector<std::string> methods;
  for (int i = 0; i < descriptor->method_count(); ++i) {
    const google::protobuf::MethodDescriptor* method = descriptor->method(i);
    methods.push_back(
        absl::StrCat(method->name(), "(", method->input_type()->full_name(),
                     ") returns (", method->output_type()->full_name(), ")"));
  }
  return methods;
}

absl::StatusOr<std::string> ReflectionClient::Call(
    const std::string& method_name, const std::string& json_request,
    double timeout_seconds) {
  const std::string dotted = absl::StrReplaceAll(method_name, {{"/", "."}});
  const size_t split = dotted.rfind('.');
  if (split == std::string::npos) {
    return absl::InvalidArgumentError(
        "method: expected package.Service/Method");
  }
  const std::string service = dotted.substr(0, split);
  if (absl::Status status = LoadSymbol(service); !status.ok()) return status;
  const google::protobuf::MethodDescriptor* method =
      pool_.FindMethodByName(dotted);
  if (method == nullptr)
    return absl::NotFoundError(absl::StrCat("no method ", dotted));
  if (method->client_streaming() || method->server_streaming()) {
    return absl::UnimplementedError("only unary methods are supported");
  }
  std::unique_ptr<google::protobuf::Message> request(
      factory_.GetPrototype(method->input_type())->New());
  google::protobuf::util::JsonParseOptions parse_options;
  if (auto status = google::protobuf::util::JsonStringToMessage(
          json_request, request.get(), parse_options);
      !status.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("request JSON: ", status.ToString()));
  }
  const std::string bytes = request->SerializeAsString();
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request_buffer(&slice, 1);

  grpc::GenericStub stub(channel_);
  grpc::CompletionQueue queue;
  grpc::ClientContext context;
  context.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::milliseconds(static_cast<int64_t>(timeout_seconds * 1000)));
  const std::string path = absl::StrCat("/", service, "/", method->name());
  auto call = stub.PrepareUnaryCall(&context, path, request_buffer, &queue);
  call->StartCall();
  grpc::ByteBuffer response_buffer;
  grpc::Status status;
  call->Finish(&response_buffer, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  queue.Next(&tag, &ok);
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
  if (!status.ok()) return FromGrpc(status);
  std::vector<grpc::Slice> slices;
  if (!response_buffer.Dump(&slices).ok())
    return absl::DataLossError("unreadable response");
  std::string response_bytes;
  for (const grpc::Slice& s : slices) {
    response_bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  }
  std::unique_ptr<google::protobuf::Message> response(
      factory_.GetPrototype(method->output_type())->New());
  if (!response->ParseFromString(response_bytes)) {
    return absl::DataLossError("response does not parse as " +
                               method->output_type()->full_name());
  }
  std::string json;
  google::protobuf::util::JsonPrintOptions print_options;
  print_options.add_whitespace = true;
  print_options.preserve_proto_field_names = false;
  if (auto printed = google::protobuf::util::MessageToJsonString(
          *response, &json, print_options);
      !printed.ok()) {
    return absl::InternalError(printed.ToString());
  }
  return json;
}

}  // namespace taaco
