#include "common/auth/principal.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace taaco::auth {

absl::string_view RoleName(Role role) {
  switch (role) {
    case Role::kRobot:
      return "robot";
    case Role::kCaregiver:
      return "caregiver";
    case Role::kService:
      return "service";
    case Role::kOperator:
      return "operator";
  }
  return "unknown";
}

absl::StatusOr<Role> ParseRole(absl::string_view name) {
  for (Role role :
       {Role::kRobot, Role::kCaregiver, Role::kService, Role::kOperator}) {
    if (name == RoleName(role)) return role;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "role \"", name, "\": expected robot, caregiver, service or operator"));
}

bool Principal::ActsFor(absl::string_view user_id) const {
  if (role == Role::kService || role == Role::kOperator) return true;
  return std::find(users.begin(), users.end(), user_id) != users.end();
}

}  // namespace taaco::auth
