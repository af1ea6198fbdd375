#ifndef TAACO_TOOLS_GRPC_CALL_REFLECTION_CLIENT_H_
#define TAACO_TOOLS_GRPC_CALL_REFLECTION_CLIENT_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor_database.h"
#include "google/protobuf/dynamic_message.h"
#include "grpc/reflection/v1alpha/reflection.pb.h"
#include "grpcpp/grpcpp.h"

namespace taaco {

// Calls any unary method of a server knowing nothing but its address, the
// way grpcurl does: the schema comes from the server's reflection service,
// requests and responses are JSON. Nothing here is generated from the
// TAACo protos.
class ReflectionClient {
 public:
  explicit ReflectionClient(std::shared_ptr<grpc::Channel> channel)
      : channel_(std::move(channel)) {}

  // Services the server lists through reflection.
  absl::StatusOr<std::vector<std::string>> ListServices();

  // Methods of `service` as "Name(Request) returns (Response)".
  absl::StatusOr<std::vector<std::string>> DescribeService(
      const std::string& service);

  // Calls "package.Service/Method" (or ".../Method") with a JSON request;
  // returns the JSON response. gRPC errors come back as their status.
  absl::StatusOr<std::string> Call(const std::string& method,
                                   const std::string& json_request,
                                   double timeout_seconds = 30);

 private:
  // One reflection exchange: the request, every response, the final status.
  absl::StatusOr<
      std::vector<grpc::reflection::v1alpha::ServerReflectionResponse>>
  Ask(const grpc::reflection::v1alpha::ServerReflectionRequest& request);
  // Loads the file defining `symbol` (and its dependencies) into the pool.
  absl::Status LoadSymbol(const std::string& symbol);

  std::shared_ptr<grpc::Channel> channel_;
  google::protobuf::SimpleDescriptorDatabase database_;
  google::protobuf::DescriptorPool pool_{&database_};
  google::protobuf::DynamicMessageFactory factory_{&pool_};
};

}  // namespace taaco

#endif  // TAACO_TOOLS_GRPC_CALL_REFLECTION_CLIENT_H_
