// The caregiver app in a real browser: the three services and
// taaco-caregiver-web on loopback over TLS with tokens, Debian's chromium
// driven by playwright-core (tests/browser/caregiver_app_scenarios.js)
// through sign-in, the robot's decisions, a correction the robot learns,
// teaching with an invalid field, what another user's caregiver sees,
// inert hostile texts, signing out and a phone-sized screen. This file sets
// up the stack and its data (caregiver tokens from taaco-admin, as an
// operator issues them), runs the scenarios and checks on the services
// what the browser did.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::StackToken;
using ::taaco::testing::TaacoStack;

constexpr char kUser[] = "grandpa-ruiz";
constexpr char kOther[] = "neighbour-kim";
constexpr char kAsleep[] = "user is asleep";  // as SmallPredictWhileAsleep
// A concept and a task named like markup: the page must show the
// characters and run nothing.
constexpr char kHostileConcept[] = "<img src=x onerror=alert(1)>";
constexpr char kHostileObject[] = "<b>mug</b><script>alert(2)</script>";

std::string SourceDir() { return TAACO_SOURCE_DIR; }

// A caregiver token for `user`, issued the way an operator issues one.
std::string CaregiverToken(const TaacoStack& stack, const std::string& user) {
  const testing::CommandOutcome issued = testing::RunCommand(absl::StrCat(
      std::getenv("TAACO_BIN_DIR"), "/taaco-admin token --key='",
      stack.signing_key_file(), "' --role=caregiver --sub=family-app-", user,
      " --users=", user, " --ttl=1h 2>/dev/null"));
  EXPECT_EQ(issued.exit_status, 0) << issued.output;
  return std::string(absl::StripAsciiWhitespace(issued.output));
}

TEST(CaregiverAppTest, ACaregiverUsesTheAppInABrowser) {
  std::unique_ptr<TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients operators(*stack);
  Clients robot(*stack, StackToken(*stack, "robot", {kUser}));
  Clients caregiver(*stack, StackToken(*stack, "caregiver", {kUser}));

  // The person's history: six tasks wanted now. The neighbour's: one about
  // a mug named like markup, with a reason named like markup.
  testing::GiveSmallVocabulary(*operators.feedback, kUser);
  testing::GiveSmallVocabulary(*operators.feedback, kOther);
  constexpr int kTasks = 6;
  ASSERT_TRUE(testing::SubmitSmallTasks(*caregiver.feedback, kUser, kTasks,
                                        v1::ADAPTATION_DO_NOW));
  {
    v1::SubmitFeedbackRequest hostile =
        testing::SmallTask(kOther, 0, v1::ADAPTATION_DO_LATER);
    hostile.set_client_request_id("hostile-mug");
    hostile.mutable_task()->set_action("handling the mug");
    hostile.mutable_task()->set_objects(0, kHostileObject);
    v1::ConceptDefinition* concept_definition = hostile.add_new_concepts();
    concept_definition->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    concept_definition->set_concept_text(kHostileConcept);
    v1::ConceptRef* why =
        hostile.mutable_preferences(0)->mutable_explanations(0);
    why->set_component(kHostileObject);
    why->set_concept_text(kHostileConcept);
    v1::SubmitFeedbackResponse response;
    const grpc::Status status =
        testing::Submit(*operators.feedback, hostile, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  absl::StatusOr<v1::ModelInfo> trained =
      testing::WaitForModel(*operators.personalization, kUser, kTasks + 1);
  ASSERT_TRUE(trained.ok()) << trained.status();

  // The robot decides about the knife while the person is asleep.
  v1::PredictResponse decided;
  ASSERT_TRUE(testing::Predict(*robot.personalization,
                               testing::SmallPredictWhileAsleep(kUser),
                               &decided)
                  .ok());
  ASSERT_FALSE(decided.decision_id().empty());
  // The journal writes within about a second; the page lists it then.
  testing::ListDecisionsOnceRecorded(*caregiver.personalization, kUser,
                                     decided.decision_id());
  const v1::Adaptation wanted = decided.adaptation() == v1::ADAPTATION_DO_LATER
                                    ? v1::ADAPTATION_NO_ACTION
                                    : v1::ADAPTATION_DO_LATER;

  const std::string output_dir =
      absl::StrCat(TAACO_BINARY_DIR, "/test-output/caregiver_app");
  std::filesystem::remove_all(output_dir);
  std::filesystem::create_directories(output_dir);
  const std::string app_log = output_dir + "/caregiver-web.log";
  // The app, with the services' own certificate (valid for 127.0.0.1).
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> app =
      testing::ServiceProcess::Start(
          "taaco-caregiver-web",
          {"--tls_cert=" + stack->server_cert_file(),
           "--tls_key=" + stack->server_key_file(),
           "--tls_ca=" + stack->ca_file(),
           "--personalization_addr=" +
               stack->address(TaacoStack::Service::kPersonalization),
           "--feedback_addr=" + stack->address(TaacoStack::Service::kFeedback)},
          "127.0.0.1:0", "", app_log);
  ASSERT_TRUE(app.ok()) << app.status();

  const std::string caregiver_token = CaregiverToken(*stack, kUser);
  const std::string config_file = output_dir + "/config.json";
  {
    nlohmann::json config = {
        {"url",
         absl::StrCat("https://127.0.0.1:", (*app)->address().substr(10), "/")},
        {"caregiverToken", caregiver_token},
        {"otherToken", CaregiverToken(*stack, kOther)},
        {"user", kUser},
        {"other", kOther},
        {"decisionId", decided.decision_id()},
        {"wanted", v1::Adaptation_Name(wanted)},
        {"asleep", kAsleep},
        {"hostileConcept", kHostileConcept},
        {"hostileObject", kHostileObject},
        {"serverCertificate", stack->server_cert_file()},
        {"screenshots", output_dir},
        {"timeoutSeconds", 240 * testing::kSlowdown},
    };
    std::ofstream(config_file) << config.dump(2);
  }
  const testing::CommandOutcome run = testing::RunCommand(absl::StrCat(
      "NODE_PATH='", TAACO_BINARY_DIR, "/browser-deps/node_modules' node '",
      SourceDir(), "/tests/browser/caregiver_app_scenarios.js' '", config_file,
      "' 2>&1"));
  std::printf("%s", run.output.c_str());
  std::filesystem::remove(config_file);  // it holds tokens
  ASSERT_EQ(run.exit_status, 0) << "the browser scenarios failed";

  // What the browser did, as the services saw it: a correction of the
  // robot's decision stored, and the model retrained from it.
  absl::StatusOr<std::vector<v1::Feedback>> feedback =
      testing::ListUserFeedback(*operators.feedback, kUser);
  ASSERT_TRUE(feedback.ok());
  int corrections = 0;
  for (const v1::Feedback& record : *feedback) {
    if (record.decision_id() != decided.decision_id()) continue;
    ++corrections;
    ASSERT_EQ(record.preferences_size(), 1);
    EXPECT_EQ(record.preferences(0).adaptation(), wanted);
    ASSERT_EQ(record.preferences(0).conditions_size(), 1);
    EXPECT_EQ(record.preferences(0).conditions(0), kAsleep);
  }
  EXPECT_EQ(corrections, 1);
  const v1::ModelInfo after =
      testing::GetModelInfo(*operators.personalization, kUser);
  EXPECT_GT(after.model_version(), trained->model_version());
  // Nothing was filed for the other person.
  absl::StatusOr<std::vector<v1::Feedback>> other =
      testing::ListUserFeedback(*operators.feedback, kOther);
  ASSERT_TRUE(other.ok());
  EXPECT_EQ(other->size(), 2u);  // the vocabulary's import and the mug
  EXPECT_EQ((*app)->Stop(), 0);

  // The app logged calls, and no token, person or feedback text.
  std::ifstream in(app_log);
  const std::string log((std::istreambuf_iterator<char>(in)),
                        std::istreambuf_iterator<char>());
  EXPECT_TRUE(log.find("\"event\":\"api_call\"") != std::string::npos);
  for (const std::string& secret : std::vector<std::string>{
           caregiver_token.substr(caregiver_token.rfind('.')),
           std::string(kUser), std::string(kOther),
           std::string("handling the knife"), std::string("drying the cups"),
           std::string("is noisy")}) {
    EXPECT_EQ(log.find(secret), std::string::npos) << secret;
  }
}

}  // namespace
}  // namespace taaco
