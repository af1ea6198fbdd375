#ifndef TAACO_COMMON_SERVER_SIZE_LIMITED_UNARY_HANDLER_H_
#define TAACO_COMMON_SERVER_SIZE_LIMITED_UNARY_HANDLER_H_

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <utility>

#include "grpc/byte_buffer.h"
#include "grpcpp/impl/rpc_service_method.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/server_callback.h"
#include "grpcpp/support/status.h"

namespace taaco {

// RESOURCE_EXHAUSTED for a request of `bytes` to `method`, which takes at
// most `max_bytes`.
grpc::Status RequestTooLarge(const std::string& method, size_t bytes,
                             size_t max_bytes);

namespace size_limit_internal {
// A request refused for its size on this thread, waiting for its handler.
void NoteRefusal(grpc_call* call, std::string method, size_t bytes,
                 size_t max_bytes);
// The refusal noted for `call`, if any; clears it.
std::optional<grpc::Status> TakeRefusal(grpc_call* call);
}  // namespace size_limit_internal

// The handler of a callback-API unary method that refuses a request larger
// than `max_bytes` before parsing it, with RESOURCE_EXHAUSTED naming the
// method, the size and the limit. The port's limit (limits::kMessageBytes)
// must fit the largest call of any method; a method whose legal requests
// are far smaller would otherwise parse megabytes into objects only to
// refuse them.
//
// Install it in the service's constructor, over the generated handler:
//   MarkMethodCallback(index, new SizeLimitedUnaryHandler<Req, Resp>(...));
template <class Request, class Response>
class SizeLimitedUnaryHandler final : public grpc::internal::MethodHandler {
 public:
  using Method = std::function<grpc::ServerUnaryReactor*(
      grpc::CallbackServerContext*, const Request*, Response*)>;

  SizeLimitedUnaryHandler(std::string method_name, size_t max_bytes,
                          Method method)
      : method_name_(std::move(method_name)),
        max_bytes_(max_bytes),
        inner_([method = std::move(method)](
                   grpc::CallbackServerContext* context, const Request* request,
                   Response* response) -> grpc::ServerUnaryReactor* {
          if (std::optional<grpc::Status> refusal =
                  size_limit_internal::TakeRefusal(context->c_call())) {
            grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
            reactor->Finish(*refusal);
            return reactor;
          }
          return method(context, request, response);
        }) {}

  void RunHandler(const HandlerParameter& param) override {
    inner_.RunHandler(param);
  }

  // gRPC parses the request on the thread that then runs the handler, with
  // the server's interceptors (all synchronous) in between: a refusal is
  // noted for this call here and answered there. An empty request stands
  // in for the refused one, so that gRPC's handler keeps its bookkeeping.
  void* Deserialize(grpc_call* call, grpc_byte_buffer* request,
                    grpc::Status* status, void** handler_data) override {
    if (request != nullptr) {
      const size_t bytes = grpc_byte_buffer_length(request);
      if (bytes > max_bytes_) {
        grpc_byte_buffer_destroy(request);
        size_limit_internal::NoteRefusal(call, method_name_, bytes, max_bytes_);
        request = grpc_raw_byte_buffer_create(nullptr, 0);
      }
    }
    return inner_.Deserialize(call, request, status, handler_data);
  }

 private:
  const std::string method_name_;
  const size_t max_bytes_;
  grpc::internal::CallbackUnaryHandler<Request, Response> inner_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_SIZE_LIMITED_UNARY_HANDLER_H_
