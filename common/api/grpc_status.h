#ifndef TAACO_COMMON_API_GRPC_STATUS_H_
#define TAACO_COMMON_API_GRPC_STATUS_H_

#include "absl/status/status.h"
#include "grpcpp/support/status.h"

namespace taaco {

// absl and gRPC share their status code numbering, so conversions keep the
// code and the message.
grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

}  // namespace taaco

#endif  // TAACO_COMMON_API_GRPC_STATUS_H_
