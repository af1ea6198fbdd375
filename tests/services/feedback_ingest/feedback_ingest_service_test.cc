// FeedbackIngestService's handlers called in-process over a real SQLite
// store, with personalization replaced by gRPC's generated mock stub: what
// a correction is built from, and what a deletion does when personalization
// cannot finish its part.
#include "services/feedback_ingest/feedback_ingest_service.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/testing/scratch_directory.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "taaco/v1/personalization_mock.grpc.pb.h"

namespace taaco {
namespace {

using ::testing::_;
using ::testing::DoAll;
using ::testing::Return;
using ::testing::SetArgPointee;

constexpr char kUser[] = "grandpa";

Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "can easily hurt someone"};
  vocabulary.state_variables = {"user is asleep", "guests are present"};
  return vocabulary;
}

// The decision personalization would return: the knife handed over now
// while the user slept.
v1::Decision KnifeDecision() {
  v1::Decision decision;
  decision.set_decision_id("d_1");
  decision.set_user_id(kUser);
  v1::Task* task = decision.mutable_task();
  task->set_action("handing over the knife");
  task->set_activity("cooking");
  task->add_objects("knife");
  task->add_locations("kitchen");
  v1::StateVariable* asleep = decision.mutable_state()->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(true);
  v1::StateVariable* guests = decision.mutable_state()->add_variables();
  guests->set_name("guests are present");
  guests->set_value(false);
  decision.mutable_answer()->set_adaptation(v1::ADAPTATION_DO_NOW);
  return decision;
}

class FeedbackIngestServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<FeedbackStore>> store =
        FeedbackStore::Open(scratch_.File("feedback.db"), SmallVocabulary());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    // Not started: what the handlers queue is read from the outbox.
    scheduler_ = std::make_unique<RetrainScheduler>(
        store_.get(), [](const std::string&) { return absl::OkStatus(); });
    service_ = std::make_unique<FeedbackIngestService>(
        store_.get(), scheduler_.get(), &personalization_);
  }

  v1::CorrectDecisionRequest Correction() {
    v1::CorrectDecisionRequest request;
    request.set_user_id(kUser);
    request.set_decision_id("d_1");
    request.set_client_request_id("c_1");
    request.set_adaptation(v1::ADAPTATION_DO_LATER);
    request.add_conditions("user is asleep");
    return request;
  }

  // Sends `request`, personalization answering with KnifeDecision().
  grpc::Status CorrectKnife(const v1::CorrectDecisionRequest& request,
                            v1::SubmitFeedbackResponse* response) {
    EXPECT_CALL(personalization_, GetDecision(_, _, _))
        .WillOnce(
            DoAll(SetArgPointee<2>(KnifeDecision()), Return(grpc::Status::OK)));
    grpc::ServerContext context;
    return service_->CorrectDecision(&context, &request, response);
  }

  testing::ScratchDirectory scratch_;
  v1::MockPersonalizationStub personalization_;
  std::unique_ptr<FeedbackStore> store_;
  std::unique_ptr<RetrainScheduler> scheduler_;
  std::unique_ptr<FeedbackIngestService> service_;
};

TEST_F(FeedbackIngestServiceTest, ACorrectionIsFeedbackOnTheDecisionsTask) {
  v1::SubmitFeedbackResponse response;
  ASSERT_TRUE(CorrectKnife(Correction(), &response).ok());
  absl::StatusOr<v1::Feedback> stored =
      store_->Get(kUser, response.feedback_id());
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->decision_id(), "d_1");
  EXPECT_EQ(stored->task().action(), "handing over the knife");
  ASSERT_EQ(stored->preferences_size(), 1);
  EXPECT_EQ(stored->preferences(0).adaptation(), v1::ADAPTATION_DO_LATER);
  EXPECT_EQ(stored->preferences(0).conditions(0), "user is asleep");
}

TEST_F(FeedbackIngestServiceTest, AReasonThatDidNotHoldIsRefusedByName) {
  v1::CorrectDecisionRequest request = Correction();
  request.add_conditions("guests are present");
  v1::SubmitFeedbackResponse response;
  const grpc::Status status = CorrectKnife(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "conditions[1]: "))
      << status.error_message();
  absl::StatusOr<std::vector<v1::Feedback>> stored = store_->List(kUser, 0, 10);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->empty());
}

TEST_F(FeedbackIngestServiceTest, AnUnknownOrUnreachableDecisionStoresNothing) {
  EXPECT_CALL(personalization_, GetDecision(_, _, _))
      .WillOnce(Return(grpc::Status(grpc::StatusCode::NOT_FOUND, "no")))
      .WillOnce(Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  const v1::CorrectDecisionRequest request = Correction();
  v1::SubmitFeedbackResponse response;
  grpc::ServerContext first;
  const grpc::Status unknown =
      service_->CorrectDecision(&first, &request, &response);
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(absl::StartsWith(unknown.error_message(), "decision_id: "));
  grpc::ServerContext second;
  EXPECT_EQ(
      service_->CorrectDecision(&second, &request, &response).error_code(),
      grpc::StatusCode::UNAVAILABLE);
  absl::StatusOr<std::vector<v1::Feedback>> stored = store_->List(kUser, 0, 10);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->empty());
}

TEST_F(FeedbackIngestServiceTest,
       ADeletionPersonalizationCouldNotFinishIsFinishedByARepeat) {
  v1::SubmitFeedbackResponse corrected;
  ASSERT_TRUE(CorrectKnife(Correction(), &corrected).ok());
  v1::DeleteModelResponse model_deleted;
  model_deleted.set_versions_deleted(2);
  v1::DeleteDecisionsResponse decisions_deleted;
  decisions_deleted.set_decisions_deleted(7);
  EXPECT_CALL(personalization_, DeleteModel(_, _, _))
      .Times(2)
      .WillRepeatedly(
          DoAll(SetArgPointee<2>(model_deleted), Return(grpc::Status::OK)));
  EXPECT_CALL(personalization_, DeleteDecisions(_, _, _))
      .WillOnce(Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")))
      .WillOnce(
          DoAll(SetArgPointee<2>(decisions_deleted), Return(grpc::Status::OK)));
  v1::DeleteUserRequest request;
  request.set_user_id(kUser);
  v1::DeleteUserResponse response;
  grpc::ServerContext first;
  const grpc::Status unfinished =
      service_->DeleteUser(&first, &request, &response);
  EXPECT_EQ(unfinished.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_TRUE(
      absl::StrContains(unfinished.error_message(), "call DeleteUser again"));
  // The feedback is gone already; the outbox keeps the user until the end.
  absl::StatusOr<std::vector<v1::Feedback>> stored = store_->List(kUser, 0, 10);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->empty());
  absl::StatusOr<int64_t> pending = store_->CountPendingRetrains();
  ASSERT_TRUE(pending.ok());
  EXPECT_EQ(*pending, 1);

  grpc::ServerContext second;
  v1::DeleteUserResponse repeated;
  ASSERT_TRUE(service_->DeleteUser(&second, &request, &repeated).ok());
  EXPECT_EQ(repeated.feedback_deleted(), 0);
  EXPECT_TRUE(repeated.model_deleted());
  EXPECT_EQ(repeated.decisions_deleted(), 7);
  pending = store_->CountPendingRetrains();
  ASSERT_TRUE(pending.ok());
  EXPECT_EQ(*pending, 0);
}

}  // namespace
}  // namespace taaco
