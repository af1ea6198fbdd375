#include "common/server/size_limited_unary_handler.h"

#include "absl/strings/str_cat.h"

namespace taaco {

grpc::Status RequestTooLarge(const std::string& method, size_t bytes,
                             size_t max_bytes) {
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      absl::StrCat("request: ", bytes, " bytes; ", method,
                                   " takes at most ", max_bytes));
}

namespace size_limit_internal {
namespace {

struct Refusal {
  grpc_call* call = nullptr;
  grpc::Status status;
};

thread_local Refusal pending_refusal;

}  // namespace

void NoteRefusal(grpc_call* call, std::string method, size_t bytes,
                 size_t max_bytes) {
  pending_refusal = {call, RequestTooLarge(method, bytes, max_bytes)};
}

std::optional<grpc::Status> TakeRefusal(grpc_call* call) {
  if (pending_refusal.call == nullptr) return std::nullopt;
  // A refusal of another call is stale (its handler never ran here).
  Refusal refusal = std::exchange(pending_refusal, {});
  if (refusal.call != call) return std::nullopt;
  return refusal.status;
}

}  // namespace size_limit_internal
}  // namespace taaco
