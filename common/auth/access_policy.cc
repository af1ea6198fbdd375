#include "common/auth/access_policy.h"

#include <algorithm>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/auth/method_names.h"

namespace taaco::auth {
namespace {

constexpr Role kRobot = Role::kRobot;
constexpr Role kCaregiver = Role::kCaregiver;
constexpr Role kService = Role::kService;
constexpr Role kOperator = Role::kOperator;
constexpr bool kChanges = true;

}  // namespace

const std::vector<MethodRule>& AccessRules() {
  static const auto* rules = new std::vector<MethodRule>{
      // Personalization: robots and caregivers read predictions for their
      // users; feedback-ingest (a service) retrains and deletes models.
      {methods::kPredict, {kRobot, kCaregiver, kOperator}},
      {methods::kPredictBatch, {kRobot, kCaregiver, kOperator}},
      {methods::kGetModelInfo, {kRobot, kCaregiver, kOperator}},
      {methods::kTrain, {kService, kOperator}, true, kChanges},
      {methods::kDeleteModel, {kService, kOperator}, true, kChanges},
      {methods::kTrainPrior, {kOperator}, false, kChanges},
      // A caregiver undoes what the robot learnt; a robot never does.
      {methods::kRollbackModel, {kCaregiver, kOperator}, true, kChanges},
      {methods::kUnpinModel, {kCaregiver, kOperator}, true, kChanges},
      // The decision journal: what the robot was told, read by the user's
      // robots and caregivers; feedback-ingest reads a decision to file its
      // correction, and deletes a deleted user's.
      {methods::kListDecisions, {kRobot, kCaregiver, kOperator}},
      {methods::kSuggestQuestions, {kRobot, kCaregiver, kOperator}},
      {methods::kGetDecision, {kRobot, kCaregiver, kService, kOperator}},
      {methods::kDeleteDecisions, {kService, kOperator}, true, kChanges},
      // Feedback: caregivers for their users; personalization (a service)
      // reads what it trains from.
      {methods::kSubmitFeedback, {kCaregiver, kOperator}, true, kChanges},
      {methods::kListFeedback, {kCaregiver, kService, kOperator}},
      {methods::kGetFeedback, {kCaregiver, kOperator}},
      {methods::kDeleteFeedback, {kCaregiver, kOperator}, true, kChanges},
      {methods::kAddConcept, {kCaregiver, kOperator}, true, kChanges},
      {methods::kGetVocabulary, {kCaregiver, kService, kOperator}},
      {methods::kDeleteUser, {kOperator}, true, kChanges},
      {methods::kImportPersona, {kOperator}, true, kChanges},
      // Consent to the population prior: caregivers for their users;
      // personalization reads who consents (and only then their feedback).
      {methods::kSetPriorConsent, {kCaregiver, kOperator}, true, kChanges},
      {methods::kGetPriorConsent, {kCaregiver, kOperator}},
      {methods::kListPriorContributors, {kService, kOperator}, false},
      // Corrections of decisions: caregivers for their users;
      // personalization reads which decisions were corrected.
      {methods::kCorrectDecision, {kCaregiver, kOperator}, true, kChanges},
      {methods::kListCorrections, {kService, kOperator}},
      // Concept scores are shared by every household: services ask, only
      // operators write or read the counters.
      {methods::kScore, {kService, kOperator}, false},
      {methods::kEmbed, {kService, kOperator}, false},
      {methods::kImportScores, {kOperator}, false, kChanges},
      {methods::kGetStats, {kOperator}, false},
      // Each service's audit log: operators only.
      {methods::kListPersonalizationAuditEvents, {kOperator}, false},
      {methods::kListFeedbackAuditEvents, {kOperator}, false},
      {methods::kListScoringAuditEvents, {kOperator}, false},
  };
  return *rules;
}

const MethodRule* FindRule(absl::string_view method) {
  for (const MethodRule& rule : AccessRules()) {
    if (method == rule.method) return &rule;
  }
  return nullptr;
}

bool IsAudited(absl::string_view method, const Role* role) {
  const MethodRule* rule = FindRule(method);
  if (rule == nullptr) return false;  // health, reflection
  return rule->changes_data || (role != nullptr && *role == Role::kOperator);
}

bool IsPublicMethod(absl::string_view method) {
  return absl::StartsWith(method, "/grpc.health.v1.Health/");
}

absl::Status AuthorizeRole(const Principal& principal,
                           absl::string_view method) {
  const MethodRule* rule = FindRule(method);
  if (rule == nullptr) return absl::OkStatus();  // reflection
  if (std::find(rule->roles.begin(), rule->roles.end(), principal.role) ==
      rule->roles.end()) {
    return absl::PermissionDeniedError(
        absl::StrCat("a ", RoleName(principal.role), " token may not call ",
                     method.substr(method.rfind('/') + 1)));
  }
  return absl::OkStatus();
}

absl::Status Authorize(const Principal& principal, absl::string_view method,
                       absl::string_view user_id) {
  if (absl::Status role = AuthorizeRole(principal, method); !role.ok()) {
    return role;
  }
  const MethodRule* rule = FindRule(method);
  if (rule != nullptr && rule->per_user && !principal.ActsFor(user_id)) {
    return absl::PermissionDeniedError(
        "this token does not act for the user named in the request");
  }
  return absl::OkStatus();
}

}  // namespace taaco::auth
