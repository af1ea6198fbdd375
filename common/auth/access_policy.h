#ifndef TAACO_COMMON_AUTH_ACCESS_POLICY_H_
#define TAACO_COMMON_AUTH_ACCESS_POLICY_H_

#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "common/auth/principal.h"

namespace taaco::auth {

// Who may call what: one rule per RPC of the three services, the README's
// role matrix as code.
struct MethodRule {
  const char* method;  // full name, e.g. "/taaco.v1.Personalization/Predict"
  std::vector<Role> roles;
  // Robots and caregivers only for the users their token names (the
  // request's user_id); services and operators for anyone.
  bool per_user = true;
  // Changes or deletes data, consent or a vocabulary, imports or trains:
  // recorded in the serving service's audit log whoever calls (operators'
  // calls of any method are recorded too).
  bool changes_data = false;
};

// Whether a call of `method` by a caller of `role` (none: a port without
// tokens) belongs in the audit log: methods that change data, and anything
// an operator does to a person's data.
bool IsAudited(absl::string_view method, const Role* role);

// The rules, for tests and the README's table.
const std::vector<MethodRule>& AccessRules();

// The rule of `method`, or null for a method without one (server
// reflection: any authenticated caller; health: anyone).
const MethodRule* FindRule(absl::string_view method);

// OK if `principal`'s role may call `method` at all (methods without a
// rule: any role), PERMISSION_DENIED naming the role and method otherwise.
absl::Status AuthorizeRole(const Principal& principal,
                           absl::string_view method);

// AuthorizeRole, and for per-user methods whether the principal acts for
// `user_id`. PERMISSION_DENIED otherwise, saying neither whose data was
// asked for nor whether it exists.
absl::Status Authorize(const Principal& principal, absl::string_view method,
                       absl::string_view user_id);

// Methods that need no token at all: the standard health service, which
// load balancers and orchestrators probe.
bool IsPublicMethod(absl::string_view method);

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_ACCESS_POLICY_H_
