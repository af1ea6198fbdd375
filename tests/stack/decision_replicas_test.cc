// The decision journal across replicas sharing PostgreSQL: a decision
// recorded by one personalization replica is listed by another, corrected
// through feedback-ingest talking to that other one, and the correction is
// learnt and shown on the first; DeleteUser removes the decisions for all.
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/time/clock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::In;

constexpr char kUser[] = "replicated-grandma";
constexpr char kAsleep[] = "user is asleep";

v1::PredictRequest WhileAsleep() {
  v1::PredictRequest request = testing::SmallPredict(kUser);
  request.set_num_explanations(3);
  v1::StateVariable* asleep = request.mutable_state()->add_variables();
  asleep->set_name(kAsleep);
  asleep->set_value(true);
  return request;
}

TEST(DecisionReplicasTest, RecordedOnOneReplicaCorrectedThroughAnother) {
  // feedback-ingest reaches only the second replica.
  std::unique_ptr<testing::PersonalizationReplicas> stack =
      testing::StartPersonalizationReplicas(/*retrains_to=*/1);
  ASSERT_NE(stack, nullptr);
  v1::FeedbackIngest::Stub* feedback_stub = stack->feedback_stub.get();
  v1::Personalization::Stub* on_first = stack->personalization[0].get();
  v1::Personalization::Stub* on_second = stack->personalization[1].get();

  testing::GiveSmallVocabulary(*feedback_stub, kUser);
  constexpr int kTasks = 6;
  for (int i = 0; i < kTasks; ++i) {
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(
        testing::Submit(*feedback_stub,
                        testing::SmallTask(kUser, i, v1::ADAPTATION_DO_NOW),
                        &response)
            .ok());
  }
  ASSERT_TRUE(testing::WaitForModel(*on_first, kUser, kTasks + 1).ok());

  v1::PredictResponse before;
  ASSERT_TRUE(testing::Predict(*on_first, WhileAsleep(), &before).ok());
  ASSERT_FALSE(before.decision_id().empty());
  ASSERT_EQ(before.adaptation(), v1::ADAPTATION_DO_NOW);

  // The other replica lists it (once the first has written it).
  auto listed_on = [](v1::Personalization::Stub& stub,
                      const std::string& decision_id) {
    for (int attempt = 0; attempt < 100; ++attempt) {
      grpc::ClientContext context;
      context.set_deadline(In(10));
      v1::ListDecisionsRequest request;
      request.set_user_id(kUser);
      v1::ListDecisionsResponse response;
      if (!stub.ListDecisions(&context, request, &response).ok()) return false;
      for (const v1::Decision& decision : response.decisions()) {
        if (decision.decision_id() == decision_id) return true;
      }
      absl::SleepFor(absl::Milliseconds(100));
    }
    return false;
  };
  ASSERT_TRUE(listed_on(*on_second, before.decision_id()));

  // Corrected through feedback-ingest, which reads it from the second.
  v1::CorrectDecisionRequest correction;
  correction.set_user_id(kUser);
  correction.set_decision_id(before.decision_id());
  correction.set_adaptation(v1::ADAPTATION_DO_LATER);
  correction.add_conditions(kAsleep);
  correction.set_client_request_id("replicas-correction");
  v1::SubmitFeedbackResponse filed;
  {
    grpc::ClientContext context;
    context.set_deadline(In(20));
    const grpc::Status status =
        feedback_stub->CorrectDecision(&context, correction, &filed);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  // Learnt, and served by the first replica.
  ASSERT_TRUE(testing::WaitForModel(*on_first, kUser, kTasks + 2).ok());
  v1::PredictResponse after;
  ASSERT_TRUE(testing::Predict(*on_first, WhileAsleep(), &after).ok());
  EXPECT_EQ(after.adaptation(), v1::ADAPTATION_DO_LATER);
  {
    grpc::ClientContext context;
    v1::GetDecisionRequest request;
    request.set_user_id(kUser);
    request.set_decision_id(before.decision_id());
    v1::Decision decision;
    ASSERT_TRUE(on_first->GetDecision(&context, request, &decision).ok());
    ASSERT_EQ(decision.correction_feedback_ids_size(), 1);
    EXPECT_EQ(decision.correction_feedback_ids(0), filed.feedback_id());
  }

  // DeleteUser (through the second replica) empties the journal for both
  // (once the first replica has written its second decision: a decision
  // still queued on another replica is written after the deletion).
  ASSERT_TRUE(listed_on(*on_second, after.decision_id()));
  {
    grpc::ClientContext context;
    v1::DeleteUserRequest request;
    request.set_user_id(kUser);
    v1::DeleteUserResponse deleted;
    const grpc::Status status =
        feedback_stub->DeleteUser(&context, request, &deleted);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(deleted.decisions_deleted(), 2);
  }
  grpc::ClientContext context;
  v1::ListDecisionsRequest request;
  request.set_user_id(kUser);
  v1::ListDecisionsResponse left;
  ASSERT_TRUE(on_first->ListDecisions(&context, request, &left).ok());
  EXPECT_EQ(left.decisions_size(), 0);

  // The replicas share one audit log in PostgreSQL: the deletion of the
  // decisions is in it, whichever replica is asked.
  grpc::ClientContext audit_context;
  v1::ListAuditEventsRequest audit_request;
  audit_request.set_user_id(kUser);
  v1::ListAuditEventsResponse events;
  ASSERT_TRUE(
      on_first->ListAuditEvents(&audit_context, audit_request, &events).ok());
  bool deletion = false;
  for (const v1::AuditEvent& event : events.events()) {
    deletion =
        deletion || (absl::EndsWith(event.method(), "/DeleteDecisions") &&
                     event.outcome() == "OK");
  }
  EXPECT_TRUE(deletion);
}

}  // namespace
}  // namespace taaco
