#include "common/server/caller_identity.h"

#include "absl/strings/string_view.h"

namespace taaco {

std::string CallerOf(const grpc::ServerContextBase& context) {
  const std::string peer = context.peer();
  // "ipv4:127.0.0.1:5432", "ipv6:[::1]:5432", "unix:/path".
  const absl::string_view view(peer);
  if (view.substr(0, 5) == "unix:") return peer;
  const size_t colon = view.rfind(':');
  if (colon == absl::string_view::npos || colon <= 5) return peer;
  return std::string(view.substr(0, colon));
}

}  // namespace taaco
