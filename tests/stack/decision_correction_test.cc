// The learning loop as a caregiver lives it, against the three binaries
// over TLS with tokens: a robot's Predict is recorded as a decision; the
// caregiver lists the user's decisions, corrects one by naming what the
// person wanted and why (a fact of that moment and a concept); the model
// is retrained from the correction, and the same task in the same state
// now gets the wanted adaptation with the given reason among the
// explanations. Around it: what a correction refuses (a fact that did not
// hold, a component not in the task, another user's decision), its
// idempotence, its unlinking when the feedback is deleted, the audit log
// that names who did it, and DeleteUser taking the decisions along.
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::StackToken;
using ::taaco::testing::TaacoStack;

constexpr char kUser[] = "grandpa-ruiz";
constexpr char kOther[] = "neighbour-kim";
constexpr char kAsleep[] = "user is asleep";

grpc::Status Correct(v1::FeedbackIngest::Stub& stub,
                     const v1::CorrectDecisionRequest& request,
                     v1::SubmitFeedbackResponse* response) {
  grpc::ClientContext context;
  context.set_deadline(In(20));
  return stub.CorrectDecision(&context, request, response);
}

bool HasStateReason(const v1::PredictResponse& answer) {
  for (const v1::Explanation& why : answer.explanations()) {
    if (why.state_variable() == kAsleep) return true;
  }
  return false;
}

std::string Describe(const v1::PredictResponse& answer) {
  std::string out = v1::Adaptation_Name(answer.adaptation());
  for (const v1::Explanation& why : answer.explanations()) {
    absl::StrAppend(&out, " | ", why.sentence(), " (", why.probability(), ")");
  }
  return out;
}

TEST(DecisionCorrectionTest, ACaregiverCorrectsADecisionAndTheRobotLearnsIt) {
  std::unique_ptr<TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients operators(*stack);
  Clients robot(*stack, StackToken(*stack, "robot", {kUser}));
  Clients caregiver(*stack, StackToken(*stack, "caregiver", {kUser}));

  // The user's history: household tasks they want done now.
  testing::GiveSmallVocabulary(*operators.feedback, kUser);
  constexpr int kTasks = 6;
  ASSERT_TRUE(testing::SubmitSmallTasks(*caregiver.feedback, kUser, kTasks,
                                        v1::ADAPTATION_DO_NOW));
  ASSERT_TRUE(
      testing::WaitForModel(*operators.personalization, kUser, kTasks + 1)
          .ok());

  // The robot asks, while grandpa is asleep.
  v1::PredictResponse before;
  ASSERT_TRUE(testing::Predict(*robot.personalization,
                               testing::SmallPredictWhileAsleep(kUser), &before)
                  .ok());
  ASSERT_FALSE(before.decision_id().empty());
  const v1::Adaptation wanted = before.adaptation() == v1::ADAPTATION_DO_LATER
                                    ? v1::ADAPTATION_NO_ACTION
                                    : v1::ADAPTATION_DO_LATER;
  std::printf("before: %s\n", Describe(before).c_str());

  // The caregiver finds it, with what the robot was told.
  v1::Decision decision;
  const v1::ListDecisionsResponse page = testing::ListDecisionsOnceRecorded(
      *caregiver.personalization, kUser, before.decision_id());
  for (const v1::Decision& listed : page.decisions()) {
    if (listed.decision_id() == before.decision_id()) decision = listed;
  }
  ASSERT_EQ(decision.decision_id(), before.decision_id());
  EXPECT_EQ(decision.user_id(), kUser);
  EXPECT_EQ(decision.caller_subject(), "test-robot");
  EXPECT_EQ(decision.task().action(), "handling the knife");
  EXPECT_EQ(decision.answer().adaptation(), before.adaptation());
  EXPECT_EQ(decision.answer().explanations_size(), before.explanations_size());
  EXPECT_EQ(decision.answer().model_version(), before.model_version());
  EXPECT_EQ(decision.state().variables_size(), 2);
  EXPECT_EQ(decision.correction_feedback_ids_size(), 0);

  v1::CorrectDecisionRequest correction;
  correction.set_user_id(kUser);
  correction.set_decision_id(before.decision_id());
  correction.set_adaptation(wanted);
  correction.add_conditions(kAsleep);
  v1::ConceptRef* why = correction.add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_ACTION);
  why->set_component("handling the knife");
  why->set_concept_text("is noisy");
  correction.set_client_request_id("correction-1");

  // What a correction refuses, changing nothing.
  {
    v1::CorrectDecisionRequest false_fact = correction;
    false_fact.set_conditions(0, "guests are present");
    v1::SubmitFeedbackResponse refused;
    const grpc::Status status =
        Correct(*caregiver.feedback, false_fact, &refused);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_TRUE(absl::StartsWith(status.error_message(), "conditions[0]"))
        << status.error_message();

    v1::CorrectDecisionRequest foreign_component = correction;
    foreign_component.mutable_explanations(0)->set_component("mowing the lawn");
    const grpc::Status component =
        Correct(*caregiver.feedback, foreign_component, &refused);
    EXPECT_EQ(component.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_TRUE(absl::StartsWith(component.error_message(), "explanations[0]"))
        << component.error_message();

    v1::CorrectDecisionRequest unknown = correction;
    unknown.set_decision_id("dec_00000000000000000000000000000000");
    EXPECT_EQ(Correct(*caregiver.feedback, unknown, &refused).error_code(),
              grpc::StatusCode::NOT_FOUND);
    v1::CorrectDecisionRequest no_adaptation = correction;
    no_adaptation.set_adaptation(v1::ADAPTATION_UNSPECIFIED);
    const grpc::Status adaptation =
        Correct(*caregiver.feedback, no_adaptation, &refused);
    EXPECT_EQ(adaptation.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_TRUE(absl::StartsWith(adaptation.error_message(), "adaptation"));
    absl::StatusOr<std::vector<v1::Feedback>> unchanged =
        testing::ListUserFeedback(*operators.feedback, kUser);
    ASSERT_TRUE(unchanged.ok());
    EXPECT_EQ(unchanged->size(), static_cast<size_t>(kTasks + 1));
  }

  v1::SubmitFeedbackResponse filed;
  grpc::Status status = Correct(*caregiver.feedback, correction, &filed);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_FALSE(filed.duplicate());
  // A retry is the same record; the same id for another correction is not.
  v1::SubmitFeedbackResponse retried;
  ASSERT_TRUE(Correct(*caregiver.feedback, correction, &retried).ok());
  EXPECT_TRUE(retried.duplicate());
  EXPECT_EQ(retried.feedback_id(), filed.feedback_id());
  v1::CorrectDecisionRequest reused = correction;
  reused.set_adaptation(v1::ADAPTATION_REMIND);
  EXPECT_EQ(Correct(*caregiver.feedback, reused, &retried).error_code(),
            grpc::StatusCode::ALREADY_EXISTS);

  // It is an ordinary feedback record of the decision's task, linked to it.
  {
    grpc::ClientContext context;
    v1::GetFeedbackRequest get;
    get.set_user_id(kUser);
    get.set_feedback_id(filed.feedback_id());
    v1::Feedback record;
    ASSERT_TRUE(caregiver.feedback->GetFeedback(&context, get, &record).ok());
    EXPECT_EQ(record.decision_id(), before.decision_id());
    EXPECT_EQ(record.task().action(), "handling the knife");
    ASSERT_EQ(record.preferences_size(), 1);
    EXPECT_EQ(record.preferences(0).adaptation(), wanted);
    ASSERT_EQ(record.preferences(0).conditions_size(), 1);
    EXPECT_EQ(record.preferences(0).conditions(0), kAsleep);
  }

  // The model retrains from it; the same moment now gets what was wanted.
  ASSERT_TRUE(
      testing::WaitForModel(*operators.personalization, kUser, kTasks + 2)
          .ok());
  v1::PredictResponse after;
  ASSERT_TRUE(testing::Predict(*robot.personalization,
                               testing::SmallPredictWhileAsleep(kUser), &after)
                  .ok());
  std::printf("after:  %s\n", Describe(after).c_str());
  EXPECT_EQ(after.adaptation(), wanted) << Describe(after);
  EXPECT_TRUE(HasStateReason(after)) << Describe(after);
  EXPECT_NE(after.decision_id(), before.decision_id());

  // The decision says it was corrected, and by which record.
  v1::Personalization::Stub& personalization = *caregiver.personalization;
  {
    grpc::ClientContext context;
    v1::GetDecisionRequest get;
    get.set_user_id(kUser);
    get.set_decision_id(before.decision_id());
    v1::Decision corrected;
    ASSERT_TRUE(personalization.GetDecision(&context, get, &corrected).ok());
    ASSERT_EQ(corrected.correction_feedback_ids_size(), 1);
    EXPECT_EQ(corrected.correction_feedback_ids(0), filed.feedback_id());
  }
  // Newest first: the second Predict, then the corrected one.
  {
    const v1::ListDecisionsResponse listed = testing::ListDecisionsOnceRecorded(
        personalization, kUser, after.decision_id());
    ASSERT_GE(listed.decisions_size(), 2);
    int newer = -1, older = -1;
    for (int i = 0; i < listed.decisions_size(); ++i) {
      if (listed.decisions(i).decision_id() == after.decision_id()) newer = i;
      if (listed.decisions(i).decision_id() == before.decision_id()) older = i;
    }
    ASSERT_GE(newer, 0);
    ASSERT_GE(older, 0);
    EXPECT_LT(newer, older);
    EXPECT_EQ(listed.decisions(older).correction_feedback_ids_size(), 1);
  }

  // Another user's decision is NOT_FOUND, as a missing one, to everyone.
  {
    testing::GiveSmallVocabulary(*operators.feedback, kOther);
    ASSERT_TRUE(
        testing::WaitForModel(*operators.personalization, kOther, 1).ok());
    v1::PredictResponse theirs;
    ASSERT_TRUE(testing::Predict(*operators.personalization,
                                 testing::SmallPredictWhileAsleep(kOther),
                                 &theirs)
                    .ok());
    testing::ListDecisionsOnceRecorded(*operators.personalization, kOther,
                                       theirs.decision_id());
    grpc::ClientContext context;
    v1::GetDecisionRequest get;
    get.set_user_id(kUser);
    get.set_decision_id(theirs.decision_id());
    v1::Decision none;
    const grpc::Status foreign =
        personalization.GetDecision(&context, get, &none);
    EXPECT_EQ(foreign.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_FALSE(absl::StrContains(foreign.error_message(), kOther));
    v1::CorrectDecisionRequest theirs_corrected = correction;
    theirs_corrected.set_decision_id(theirs.decision_id());
    theirs_corrected.set_client_request_id("correction-foreign");
    v1::SubmitFeedbackResponse refused;
    EXPECT_EQ(
        Correct(*caregiver.feedback, theirs_corrected, &refused).error_code(),
        grpc::StatusCode::NOT_FOUND);
  }

  // Deleting the correction unlinks it from its decision.
  {
    grpc::ClientContext context;
    v1::DeleteFeedbackRequest remove;
    remove.set_user_id(kUser);
    remove.set_feedback_id(filed.feedback_id());
    v1::DeleteFeedbackResponse removed;
    ASSERT_TRUE(
        caregiver.feedback->DeleteFeedback(&context, remove, &removed).ok());
    grpc::ClientContext get_context;
    v1::GetDecisionRequest get;
    get.set_user_id(kUser);
    get.set_decision_id(before.decision_id());
    v1::Decision unlinked;
    ASSERT_TRUE(personalization.GetDecision(&get_context, get, &unlinked).ok());
    EXPECT_EQ(unlinked.correction_feedback_ids_size(), 0);
  }

  // feedback-ingest's audit log names who corrected and who deleted, and
  // holds no id of the user, only a pseudonym that finds their entries.
  {
    v1::ListAuditEventsRequest request;
    request.set_user_id(kUser);
    request.set_page_size(1000);
    v1::ListAuditEventsResponse events;
    for (int attempt = 0; attempt < 50; ++attempt) {
      grpc::ClientContext context;
      ASSERT_TRUE(
          operators.feedback->ListAuditEvents(&context, request, &events).ok());
      bool deleted = false;
      for (const v1::AuditEvent& event : events.events()) {
        deleted = deleted || absl::EndsWith(event.method(), "/DeleteFeedback");
      }
      if (deleted) break;
      absl::SleepFor(absl::Milliseconds(100));
    }
    int corrections_ok = 0, corrections_refused = 0, deletions = 0;
    for (const v1::AuditEvent& event : events.events()) {
      EXPECT_EQ(event.service(), "feedback-ingest");
      EXPECT_TRUE(absl::StartsWith(event.user_ref(), "u_")) << event.user_ref();
      EXPECT_FALSE(absl::StrContains(event.user_ref(), kUser));
      if (absl::EndsWith(event.method(), "/CorrectDecision")) {
        EXPECT_EQ(event.caller_subject(), "test-caregiver");
        EXPECT_EQ(event.caller_role(), "caregiver");
        (event.outcome() == "OK" ? corrections_ok : corrections_refused)++;
      }
      if (absl::EndsWith(event.method(), "/DeleteFeedback")) ++deletions;
    }
    EXPECT_EQ(corrections_ok, 2);  // the correction and its retry
    // 4 invalid, 1 reused id, 1 naming another user's decision.
    EXPECT_EQ(corrections_refused, 6);
    EXPECT_EQ(deletions, 1);
    // Newest first.
    for (int i = 1; i < events.events_size(); ++i) {
      EXPECT_GE(events.events(i - 1).time().seconds(),
                events.events(i).time().seconds());
    }
    // Only operators read it.
    grpc::ClientContext context;
    v1::ListAuditEventsResponse denied;
    EXPECT_EQ(caregiver.feedback->ListAuditEvents(&context, request, &denied)
                  .error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }

  // DeleteUser takes the decisions along.
  {
    grpc::ClientContext context;
    v1::DeleteUserRequest request;
    request.set_user_id(kUser);
    v1::DeleteUserResponse deleted;
    status = operators.feedback->DeleteUser(&context, request, &deleted);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(deleted.decisions_deleted(), 2);
    EXPECT_EQ(testing::ListDecisions(*operators.personalization, kUser)
                  .decisions_size(),
              0);
    EXPECT_EQ(testing::ListDecisions(*operators.personalization, kOther)
                  .decisions_size(),
              1);
  }
}

// Without feedback-ingest (which holds the corrections), decisions are
// still listed and read, marked as not knowing whether they were
// corrected, rather than refused.
TEST(DecisionCorrectionTest, DecisionsAreReadWhileFeedbackIngestIsDown) {
  std::unique_ptr<TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients operators(*stack);
  testing::TrainedUser(operators, kUser);
  v1::PredictResponse answer;
  ASSERT_TRUE(testing::Predict(*operators.personalization,
                               testing::SmallPredictWhileAsleep(kUser), &answer)
                  .ok());
  const v1::ListDecisionsResponse before = testing::ListDecisionsOnceRecorded(
      *operators.personalization, kUser, answer.decision_id());
  ASSERT_EQ(before.decisions_size(), 1);
  EXPECT_FALSE(before.decisions(0).corrections_unknown());

  stack->Stop(TaacoStack::Service::kFeedback);
  const v1::ListDecisionsResponse listed =
      testing::ListDecisions(*operators.personalization, kUser);
  ASSERT_EQ(listed.decisions_size(), 1);
  EXPECT_TRUE(listed.decisions(0).corrections_unknown());
  grpc::ClientContext context;
  v1::GetDecisionRequest get;
  get.set_user_id(kUser);
  get.set_decision_id(answer.decision_id());
  v1::Decision decision;
  ASSERT_TRUE(
      operators.personalization->GetDecision(&context, get, &decision).ok());
  EXPECT_TRUE(decision.corrections_unknown());
  EXPECT_EQ(decision.decision_id(), answer.decision_id());
}

}  // namespace
}  // namespace taaco
