#include "common/util/loopback_address.h"

#include "absl/strings/match.h"
#include "absl/strings/string_view.h"

namespace taaco {

bool IsLoopbackAddress(const std::string& listen) {
  const size_t colon = listen.rfind(':');
  absl::string_view host = absl::string_view(listen).substr(
      0, colon == std::string::npos ? listen.size() : colon);
  if (host == "localhost" || host == "[::1]") return true;
  return absl::StartsWith(host, "127.") &&
         host.find_first_not_of("0123456789.") == absl::string_view::npos;
}

}  // namespace taaco
