#ifndef TAACO_COMMON_AUTH_PRINCIPAL_H_
#define TAACO_COMMON_AUTH_PRINCIPAL_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace taaco::auth {

// What a token says its bearer may do (the README's role matrix).
enum class Role {
  kRobot,      // predictions for its users
  kCaregiver,  // feedback and predictions for its users
  kService,    // one TAACo service calling another
  kOperator,   // everything
};

absl::string_view RoleName(Role role);
// INVALID_ARGUMENT for anything but "robot", "caregiver", "service",
// "operator".
absl::StatusOr<Role> ParseRole(absl::string_view name);

// The verified identity behind a call.
struct Principal {
  std::string subject;  // the token's `sub`
  Role role = Role::kRobot;
  // The user ids a robot or caregiver acts for (the token's `users`);
  // ignored for services and operators.
  std::vector<std::string> users;
  std::string token_id;  // `jti`
  int64_t expires_unix = 0;
  int64_t not_before_unix = 0;  // `nbf`, 0 if absent
  int64_t issued_at_unix = 0;   // `iat`

  // Whether the principal acts for `user_id`: services and operators for
  // everyone, robots and caregivers for their users.
  bool ActsFor(absl::string_view user_id) const;
};

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_PRINCIPAL_H_
