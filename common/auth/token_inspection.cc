#include "common/auth/token_inspection.h"

#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_split.h"
#include "nlohmann/json.hpp"

namespace taaco::auth {

absl::StatusOr<std::string> UnverifiedTokenId(absl::string_view token) {
  const std::vector<absl::string_view> parts = absl::StrSplit(token, '.');
  std::string payload;
  if (parts.size() != 3 || !absl::WebSafeBase64Unescape(parts[1], &payload)) {
    return absl::InvalidArgumentError("not a JWT (header.payload.signature)");
  }
  const nlohmann::json claims =
      nlohmann::json::parse(payload, nullptr, /*allow_exceptions=*/false);
  if (!claims.is_object()) {
    return absl::InvalidArgumentError("the token's payload is not JSON");
  }
  const auto jti = claims.find("jti");
  if (jti == claims.end() || !jti->is_string() ||
      jti->get<std::string>().empty()) {
    return absl::InvalidArgumentError("the token has no id (jti)");
  }
  return jti->get<std::string>();
}

}  // namespace taaco::auth
