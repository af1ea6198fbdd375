// The role matrix as the README states it, checked against the rules, and
// every RPC of the three services' protos has a rule.
#include "common/auth/access_policy.h"

#include <map>
#include <set>
#include <string>

#include "absl/strings/str_cat.h"
#include "google/protobuf/descriptor.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.pb.h"
#include "taaco/v1/feedback_ingest.pb.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco::auth {
namespace {

// Who may call each method, as the README's table says.
const std::map<std::string, std::set<Role>>& Expected() {
  static const auto* expected = new std::map<std::string, std::set<Role>>{
      {"Predict", {Role::kRobot, Role::kCaregiver, Role::kOperator}},
      {"PredictBatch", {Role::kRobot, Role::kCaregiver, Role::kOperator}},
      {"GetModelInfo", {Role::kRobot, Role::kCaregiver, Role::kOperator}},
      {"Train", {Role::kService, Role::kOperator}},
      {"DeleteModel", {Role::kService, Role::kOperator}},
      {"TrainPrior", {Role::kOperator}},
      {"RollbackModel", {Role::kCaregiver, Role::kOperator}},
      {"UnpinModel", {Role::kCaregiver, Role::kOperator}},
      {"SubmitFeedback", {Role::kCaregiver, Role::kOperator}},
      {"ListFeedback", {Role::kCaregiver, Role::kService, Role::kOperator}},
      {"GetFeedback", {Role::kCaregiver, Role::kOperator}},
      {"DeleteFeedback", {Role::kCaregiver, Role::kOperator}},
      {"AddConcept", {Role::kCaregiver, Role::kOperator}},
      {"GetVocabulary", {Role::kCaregiver, Role::kService, Role::kOperator}},
      {"DeleteUser", {Role::kOperator}},
      {"ImportPersona", {Role::kOperator}},
      {"SetPriorConsent", {Role::kCaregiver, Role::kOperator}},
      {"GetPriorConsent", {Role::kCaregiver, Role::kOperator}},
      {"ListPriorContributors", {Role::kService, Role::kOperator}},
      {"Score", {Role::kService, Role::kOperator}},
      {"Embed", {Role::kService, Role::kOperator}},
      {"ImportScores", {Role::kOperator}},
      {"GetStats", {Role::kOperator}},
      {"ListDecisions", {Role::kRobot, Role::kCaregiver, Role::kOperator}},
      {"SuggestQuestions", {Role::kRobot, Role::kCaregiver, Role::kOperator}},
      {"GetDecision",
       {Role::kRobot, Role::kCaregiver, Role::kService, Role::kOperator}},
      {"DeleteDecisions", {Role::kService, Role::kOperator}},
      {"CorrectDecision", {Role::kCaregiver, Role::kOperator}},
      {"ListCorrections", {Role::kService, Role::kOperator}},
      // Each of the three services has its own.
      {"ListAuditEvents", {Role::kOperator}},
  };
  return *expected;
}

Principal Of(Role role, std::vector<std::string> users = {}) {
  Principal principal;
  principal.subject = "p";
  principal.role = role;
  principal.users = std::move(users);
  return principal;
}

TEST(AccessPolicyTest, EveryRpcOfEveryServiceHasTheReadmesRule) {
  int methods = 0;
  for (const google::protobuf::ServiceDescriptor* service :
       {v1::PredictRequest::descriptor()->file()->service(0),
        v1::SubmitFeedbackRequest::descriptor()->file()->service(0),
        v1::ScoreRequest::descriptor()->file()->service(0)}) {
    for (int i = 0; i < service->method_count(); ++i, ++methods) {
      const std::string name = service->method(i)->name();
      const std::string full =
          absl::StrCat("/", service->full_name(), "/", name);
      ASSERT_NE(FindRule(full), nullptr) << full;
      ASSERT_TRUE(Expected().contains(name)) << full;
      for (Role role :
           {Role::kRobot, Role::kCaregiver, Role::kService, Role::kOperator}) {
        const bool allowed = AuthorizeRole(Of(role, {"u1"}), full).ok();
        EXPECT_EQ(allowed, Expected().at(name).contains(role))
            << full << " " << RoleName(role);
      }
    }
  }
  // ListAuditEvents is one name for three methods.
  EXPECT_EQ(methods, static_cast<int>(Expected().size()) + 2);
  EXPECT_EQ(static_cast<int>(AccessRules().size()), methods);
}

// What the audit log records: every call that changes data, whoever makes
// it; everything an operator does; no reads by others.
TEST(AccessPolicyTest, ChangesAndOperatorsAreAuditedReadsAreNot) {
  const std::set<std::string> changes = {
      "Train",           "DeleteModel", "TrainPrior",     "DeleteDecisions",
      "RollbackModel",   "UnpinModel",  "SubmitFeedback", "DeleteFeedback",
      "DeleteUser",      "AddConcept",  "ImportPersona",  "SetPriorConsent",
      "CorrectDecision", "ImportScores"};
  for (const google::protobuf::ServiceDescriptor* service :
       {v1::PredictRequest::descriptor()->file()->service(0),
        v1::SubmitFeedbackRequest::descriptor()->file()->service(0),
        v1::ScoreRequest::descriptor()->file()->service(0)}) {
    for (int i = 0; i < service->method_count(); ++i) {
      const std::string name = service->method(i)->name();
      const std::string full =
          absl::StrCat("/", service->full_name(), "/", name);
      for (Role role : {Role::kRobot, Role::kCaregiver, Role::kService}) {
        EXPECT_EQ(IsAudited(full, &role), changes.contains(name))
            << full << " " << RoleName(role);
      }
      const Role op = Role::kOperator;
      EXPECT_TRUE(IsAudited(full, &op)) << full;
      EXPECT_EQ(IsAudited(full, nullptr), changes.contains(name)) << full;
    }
  }
  const Role op = Role::kOperator;
  EXPECT_FALSE(IsAudited("/grpc.health.v1.Health/Check", &op));
}

TEST(AccessPolicyTest, RobotsAndCaregiversOnlyForTheirUsers) {
  const std::string predict = "/taaco.v1.Personalization/Predict";
  EXPECT_TRUE(Authorize(Of(Role::kRobot, {"u1"}), predict, "u1").ok());
  const absl::Status other = Authorize(Of(Role::kRobot, {"u1"}), predict, "u2");
  EXPECT_EQ(other.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(other.message().find("u2"), std::string::npos)
      << "the refusal must not echo the other user: " << other;
  EXPECT_TRUE(
      Authorize(Of(Role::kService), "/taaco.v1.Personalization/Train", "anyone")
          .ok());
  EXPECT_TRUE(Authorize(Of(Role::kOperator), predict, "anyone").ok());
  // Shared scores are not per user: a service needs no user list.
  EXPECT_TRUE(
      Authorize(Of(Role::kService), "/taaco.v1.ConceptScoring/Score", "").ok());
}

TEST(AccessPolicyTest, HealthIsPublicAndReflectionNeedsOnlyAToken) {
  EXPECT_TRUE(IsPublicMethod("/grpc.health.v1.Health/Check"));
  EXPECT_TRUE(IsPublicMethod("/grpc.health.v1.Health/Watch"));
  EXPECT_FALSE(IsPublicMethod("/taaco.v1.Personalization/Predict"));
  EXPECT_FALSE(IsPublicMethod(
      "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo"));
  EXPECT_TRUE(AuthorizeRole(Of(Role::kRobot, {"u1"}),
                            "/grpc.reflection.v1alpha.ServerReflection/"
                            "ServerReflectionInfo")
                  .ok());
}

}  // namespace
}  // namespace taaco::auth
