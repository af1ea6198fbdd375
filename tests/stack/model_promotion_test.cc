// Checked promotion across the deployed services, on personaA: a training
// made bad on purpose (personalization restarted with one epoch of
// training) yields a version that is kept but not served, GetModelInfo says
// why, Predict keeps answering from the good one; a caregiver rolls back
// and pins, a robot may not, and an unknown version is NOT_FOUND; a change
// of mind is promoted. Persona-sized trainings (label accuracy): the
// rollback across replicas is model_rollback_test, and the rule itself
// promotion_check_test.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/time/clock.h"
#include "common/api/proto_conversion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::TaacoStack;

constexpr char kUser[] = "promotion-grandpa";

// personaA's first `tasks` tasks for kUser, trained.
void ImportPersonaA(TaacoStack& stack, int tasks) {
  Clients clients(stack);
  const std::string persona_dir = ResolveDataDir("") + "/personas/personaA";
  v1::ImportPersonaRequest request;
  request.set_user_id(kUser);
  request.set_preferences_jsonl(
      *ReadFileToString(persona_dir + "/preferences.jsonl"));
  request.set_all_concepts_json(
      *ReadFileToString(persona_dir + "/all_concepts.json"));
  request.set_max_tasks(tasks);
  grpc::ClientContext context;
  context.set_deadline(In(60));
  v1::ImportPersonaResponse response;
  ASSERT_TRUE(
      clients.feedback->ImportPersona(&context, request, &response).ok());
  ASSERT_TRUE(
      testing::WaitForModel(*clients.personalization, kUser, tasks).ok());
}

TEST(ModelPromotionTest, ABadTrainingIsKeptUnservedAndARollbackPins) {
  std::unique_ptr<TaacoStack> stack = testing::StartTestStack(true);
  ASSERT_NE(stack, nullptr);
  constexpr int kTasks = 20;
  ImportPersonaA(*stack, kTasks);
  const v1::ModelInfo good = [&] {
    Clients clients(*stack);
    return testing::GetModelInfo(*clients.personalization, kUser);
  }();
  ASSERT_GT(good.model_version(), 0);
  EXPECT_TRUE(good.serving().promoted());
  EXPECT_FALSE(good.pinned());
  EXPECT_GT(good.serving().replay().points(), kTasks);

  // The same feedback trained again with one epoch from scratch (the
  // configuration changed, so the good model does not stand for it).
  stack->set_extra_flags(TaacoStack::Service::kPersonalization,
                         {"--config_overrides=max_epochs=1"});
  ASSERT_TRUE(stack->Restart(TaacoStack::Service::kPersonalization).ok());
  Clients clients(*stack);
  const v1::TrainResponse trained = testing::TrainAndWait(clients, kUser);
  std::cout << "a one-epoch training: " << trained.DebugString();
  EXPECT_GT(trained.model_version(), good.model_version());
  EXPECT_TRUE(trained.rejected());
  EXPECT_FALSE(trained.rejection_reason().empty());
  const v1::ModelInfo after =
      testing::GetModelInfo(*clients.personalization, kUser);
  std::cout << "GetModelInfo after it: serving "
            << after.serving().DebugString() << "latest_candidate "
            << after.latest_candidate().DebugString();
  EXPECT_EQ(after.latest_candidate().version(), trained.model_version());
  EXPECT_FALSE(after.latest_candidate().promoted());
  EXPECT_EQ(after.latest_candidate().rejection_reason(),
            trained.rejection_reason());
  EXPECT_EQ(after.latest_candidate().baseline(),
            "version " + std::to_string(good.model_version()));
  EXPECT_EQ(after.model_version(), good.model_version());
  EXPECT_EQ(after.serving().version(), good.model_version());
  EXPECT_EQ(testing::PredictSmallTask(*clients.personalization, kUser)
                .model_version(),
            good.model_version());
  // Asked again, the same training stands rejected (nothing retrained).
  const v1::TrainResponse again = testing::TrainAndWait(clients, kUser);
  EXPECT_EQ(again.model_version(), trained.model_version());
  EXPECT_TRUE(again.rejected());
  // Audited as what personalization did on its own.
  {
    grpc::ClientContext context;
    context.set_deadline(In(20));
    v1::ListAuditEventsRequest request;
    request.set_user_id(kUser);
    v1::ListAuditEventsResponse events;
    ASSERT_TRUE(
        clients.personalization->ListAuditEvents(&context, request, &events)
            .ok());
    int rejected = 0, promoted = 0;
    for (const v1::AuditEvent& event : events.events()) {
      rejected += event.method() == "model_rejected";
      promoted += event.method() == "model_promoted";
    }
    EXPECT_EQ(rejected, 1);
    EXPECT_GE(promoted, 1);
  }

  // A robot may not roll back; an unknown version is NOT_FOUND; neither
  // changes anything.
  {
    Clients robot(*stack, testing::StackToken(*stack, "robot", {kUser}));
    v1::ModelInfo info;
    EXPECT_EQ(testing::RollbackModel(*robot.personalization, kUser,
                                     good.model_version(), &info)
                  .error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  Clients caregiver(*stack, testing::StackToken(*stack, "caregiver", {kUser}));
  v1::ModelInfo info;
  EXPECT_EQ(
      testing::RollbackModel(*caregiver.personalization, kUser, 999, &info)
          .error_code(),
      grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(testing::RollbackModel(*caregiver.personalization, kUser, 0, &info)
                .error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_FALSE(testing::GetModelInfo(*clients.personalization, kUser).pinned());

  // The caregiver serves the rejected one after all (they decide), pinned.
  const int64_t candidate = after.latest_candidate().version();
  ASSERT_TRUE(testing::RollbackModel(*caregiver.personalization, kUser,
                                     candidate, &info)
                  .ok());
  EXPECT_EQ(info.model_version(), candidate);
  EXPECT_TRUE(info.pinned());
  EXPECT_EQ(testing::PredictSmallTask(*clients.personalization, kUser)
                .model_version(),
            candidate);
  // And back to the good one.
  ASSERT_TRUE(testing::RollbackModel(*caregiver.personalization, kUser,
                                     good.model_version(), &info)
                  .ok());
  EXPECT_EQ(info.model_version(), good.model_version());
  EXPECT_TRUE(info.pinned());
  EXPECT_EQ(testing::PredictSmallTask(*clients.personalization, kUser)
                .model_version(),
            good.model_version());
  // Unpinned: the feedback is trained again and judged; the one-epoch
  // training it already judged stays rejected, the good one serves.
  {
    grpc::ClientContext context;
    context.set_deadline(In(120 * testing::kSlowdown));
    v1::UnpinModelRequest request;
    request.set_user_id(kUser);
    request.set_wait(true);
    const grpc::Status status =
        caregiver.personalization->UnpinModel(&context, request, &info);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  EXPECT_FALSE(info.pinned());
  EXPECT_EQ(info.model_version(), good.model_version());
}

// A person who said to leave a task alone now wants it done: the new
// version acts where the old feedback said no action, and is promoted,
// because the replay expects the latest preferences.
TEST(ModelPromotionTest, AChangeOfMindIsPromoted) {
  std::unique_ptr<TaacoStack> stack = testing::StartTestStack(true);
  ASSERT_NE(stack, nullptr);
  constexpr int kTasks = 20;
  ImportPersonaA(*stack, kTasks);
  const std::vector<TaskFeedback> tasks =
      *ParsePreferencesJsonl(*ReadFileToString(
          ResolveDataDir("") + "/personas/personaA/preferences.jsonl"));
  const TaskFeedback* left_alone = nullptr;
  for (int i = 0; i < kTasks && left_alone == nullptr; ++i) {
    if (tasks[i].levels.back().adaptation == Adaptation::kNoAction) {
      left_alone = &tasks[i];
    }
  }
  ASSERT_NE(left_alone, nullptr) << "personaA leaves none of its tasks alone";
  Clients clients(*stack);
  const v1::ModelInfo before =
      testing::GetModelInfo(*clients.personalization, kUser);
  v1::SubmitFeedbackRequest change;
  change.set_user_id(kUser);
  change.set_client_request_id("change-of-mind");
  *change.mutable_task() = TaskToProto(left_alone->task);
  change.add_preferences()->set_adaptation(v1::ADAPTATION_DO_NOW);
  v1::SubmitFeedbackResponse filed;
  ASSERT_TRUE(testing::Submit(*clients.feedback, change, &filed).ok());
  absl::StatusOr<v1::ModelInfo> after =
      testing::WaitForModel(*clients.personalization, kUser, kTasks + 1);
  ASSERT_TRUE(after.ok()) << after.status();
  std::cout << "after the change of mind: " << after->serving().DebugString();
  EXPECT_GT(after->model_version(), before.model_version());
  EXPECT_TRUE(after->serving().promoted());
  EXPECT_EQ(after->serving().new_prohibited_errors(), 0);
  EXPECT_EQ(after->latest_candidate().version(), 0);
}

}  // namespace
}  // namespace taaco
