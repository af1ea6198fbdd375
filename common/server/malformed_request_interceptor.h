#ifndef TAACO_COMMON_SERVER_MALFORMED_REQUEST_INTERCEPTOR_H_
#define TAACO_COMMON_SERVER_MALFORMED_REQUEST_INTERCEPTOR_H_

#include "grpcpp/support/server_interceptor.h"

namespace taaco {

// What a request that is no message of its method's type is told.
inline constexpr char kMalformedRequestMessage[] =
    "request: not a valid message of this method's type (malformed "
    "protobuf, or a string field that is not UTF-8)";

// A request gRPC could not parse (not protobuf, or a string field that is
// not UTF-8) never reaches a handler, and gRPC answers it INTERNAL or
// UNIMPLEMENTED with no message: a status clients retry or page someone
// for. This turns that answer into INVALID_ARGUMENT saying what was wrong
// with the request. Calls that got their request are left alone.
class MalformedRequestInterceptorFactory
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_MALFORMED_REQUEST_INTERCEPTOR_H_
