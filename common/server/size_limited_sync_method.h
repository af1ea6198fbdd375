#ifndef TAACO_COMMON_SERVER_SIZE_LIMITED_SYNC_METHOD_H_
#define TAACO_COMMON_SERVER_SIZE_LIMITED_SYNC_METHOD_H_

#include <cstddef>

#include "common/server/malformed_request_interceptor.h"
#include "common/server/size_limited_unary_handler.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/byte_buffer.h"
#include "grpcpp/support/method_handler.h"
#include "grpcpp/support/status.h"
#include "grpcpp/support/sync_stream.h"

namespace taaco {

// The index of `method` in the service `service_full_name` (its position in
// the .proto, which is how generated services number their methods).
// Aborts if there is no such method: a misspelt name is a programming
// error, found the first time the service is built.
int MethodIndex(const char* service_full_name, const char* method);

// Gives a generated synchronous service (`Base`, e.g. v1::X::Service)
// per-method request limits. gRPC's synchronous server parses a unary
// request before any code of the service runs, and gRPC 1.51 reads no
// per-method receive limit from anywhere, so a method whose legal requests
// are a few kilobytes would parse up to the port's limit into objects only
// to refuse them. A limited method is served as gRPC's "streamed unary"
// instead (Service::MarkMethodStreamed: one read, then one write): it
// receives the request's bytes, measures them, and parses only a request
// within its limit. Larger ones get RESOURCE_EXHAUSTED naming the method,
// the size and the limit; bytes that are no message of the method's type
// get INVALID_ARGUMENT. The service's own handler is then called as
// before. Interceptors see such a request as a grpc::ByteBuffer
// (AuditInterceptor reads its user id from the bytes).
template <class Base>
class WithRequestSizeLimits : public Base {
 protected:
  // `service_full_name`: the generated service's, e.g.
  // v1::X::service_full_name().
  explicit WithRequestSizeLimits(const char* service_full_name)
      : service_full_name_(service_full_name) {}

  const char* service_full_name() const { return service_full_name_; }

  // Serves `method` through `handler` (a handler of the service deriving
  // from this), refusing requests over `max_bytes` unparsed. Call it in
  // the service's constructor.
  template <class Service, class Request, class Response>
  void LimitRequestBytes(const char* method, size_t max_bytes,
                         grpc::Status (Service::*handler)(grpc::ServerContext*,
                                                          const Request*,
                                                          Response*)) {
    Service* service = static_cast<Service*>(this);
    using Streamer = grpc::ServerUnaryStreamer<grpc::ByteBuffer, Response>;
    this->MarkMethodStreamed(
        MethodIndex(service_full_name_, method),
        new grpc::internal::StreamedUnaryHandler<grpc::ByteBuffer, Response>(
            [method, max_bytes, service, handler](
                grpc::ServerContext* context,
                Streamer* stream) -> grpc::Status {
              grpc::ByteBuffer bytes;
              if (!stream->Read(&bytes)) {
                return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                    "request: none received");
              }
              const size_t size = bytes.Length();
              if (size > max_bytes) {
                bytes.Clear();
                return RequestTooLarge(method, size, max_bytes);
              }
              Request request;
              if (!grpc::SerializationTraits<Request>::Deserialize(&bytes,
                                                                   &request)
                       .ok()) {
                return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                    kMalformedRequestMessage);
              }
              Response response;
              grpc::Status status =
                  (service->*handler)(context, &request, &response);
              // A client that went away meanwhile gets nothing either way.
              if (status.ok()) stream->Write(response);
              return status;
            }));
  }

 private:
  const char* const service_full_name_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_SIZE_LIMITED_SYNC_METHOD_H_
