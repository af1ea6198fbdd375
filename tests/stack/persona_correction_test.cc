// Corrections at a persona's scale: personaA's first 40 tasks train the
// model; of the held-out tasks whose answer (no facts known) differs from
// what the persona wants, three are corrected through CorrectDecision with
// the persona's own reasons. After the retrain each of the three gets the
// wanted adaptation, and the answers on the 40 training tasks barely move.
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/api/proto_conversion.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;

constexpr char kUser[] = "persona-a-corrected";
constexpr int kTrainTasks = 40;
constexpr int kCorrections = 3;

v1::PredictResponse Answer(v1::Personalization::Stub& stub, const Task& task) {
  v1::PredictRequest request;
  request.set_user_id(kUser);
  *request.mutable_task() = TaskToProto(task);
  request.set_num_explanations(3);
  v1::PredictResponse response;
  const grpc::Status status = testing::Predict(stub, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

TEST(PersonaCorrectionTest, CorrectedHeldOutTasksAreLearntAndTheRestStays) {
  const std::string dir = ResolveDataDir("") + "/personas/personaA";
  absl::StatusOr<std::string> jsonl =
      ReadFileToString(dir + "/preferences.jsonl");
  absl::StatusOr<std::string> concepts =
      ReadFileToString(dir + "/all_concepts.json");
  ASSERT_TRUE(jsonl.ok() && concepts.ok());
  absl::StatusOr<std::vector<TaskFeedback>> tasks =
      ParsePreferencesJsonl(*jsonl);
  absl::StatusOr<Vocabulary> vocabulary = ParseVocabularyJson(*concepts);
  ASSERT_TRUE(tasks.ok() && vocabulary.ok());

  std::unique_ptr<testing::TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/true);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  {
    v1::ImportPersonaRequest request;
    request.set_user_id(kUser);
    request.set_preferences_jsonl(*jsonl);
    request.set_all_concepts_json(*concepts);
    request.set_max_tasks(kTrainTasks);
    grpc::ClientContext context;
    v1::ImportPersonaResponse response;
    ASSERT_TRUE(
        clients.feedback->ImportPersona(&context, request, &response).ok());
  }
  ASSERT_TRUE(
      testing::WaitForModel(*clients.personalization, kUser, kTrainTasks, 600)
          .ok());

  std::vector<Adaptation> trained_before;
  for (int i = 0; i < kTrainTasks; ++i) {
    trained_before.push_back(*AdaptationFromProto(
        Answer(*clients.personalization, (*tasks)[i].task).adaptation()));
  }
  // No facts known: every variable unknown, so the persona's default level.
  const std::vector<StateValue> unknown(vocabulary->state_variables.size(),
                                        StateValue::kUnknown);
  struct Corrected {
    int task;
    v1::Adaptation wanted;
    std::string decision_id;
  };
  std::vector<Corrected> corrected;
  int held_out_wrong = 0;
  for (size_t i = kTrainTasks; i < tasks->size(); ++i) {
    const TaskFeedback& feedback = (*tasks)[i];
    const v1::Adaptation wanted =
        AdaptationToProto(ResolveAdaptation(feedback, *vocabulary, unknown));
    const v1::PredictResponse answer =
        Answer(*clients.personalization, feedback.task);
    if (answer.adaptation() == wanted) continue;
    ++held_out_wrong;
    if (static_cast<int>(corrected.size()) < kCorrections) {
      corrected.push_back({static_cast<int>(i), wanted, answer.decision_id()});
    }
  }
  std::printf("held-out tasks answered otherwise than wanted: %d of %zu\n",
              held_out_wrong, tasks->size() - kTrainTasks);
  ASSERT_EQ(static_cast<int>(corrected.size()), kCorrections);
  absl::SleepFor(absl::Milliseconds(1500));  // the journal's write

  for (const Corrected& c : corrected) {
    // The persona's reasons for its default level.
    const TaskFeedback& feedback = (*tasks)[c.task];
    v1::CorrectDecisionRequest request;
    request.set_user_id(kUser);
    request.set_decision_id(c.decision_id);
    request.set_adaptation(c.wanted);
    request.set_client_request_id(absl::StrCat("persona-correction-", c.task));
    for (const PreferenceLevel& level : feedback.levels) {
      if (!level.conditions.empty()) continue;
      for (const ConceptPair& pair : level.explanations) {
        *request.add_explanations() = ConceptPairToProto(pair);
      }
      break;
    }
    grpc::ClientContext context;
    context.set_deadline(In(30));
    v1::SubmitFeedbackResponse response;
    const grpc::Status status =
        clients.feedback->CorrectDecision(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  ASSERT_TRUE(testing::WaitForModel(*clients.personalization, kUser,
                                    kTrainTasks + kCorrections, 600)
                  .ok());
  int learnt = 0;
  for (const Corrected& c : corrected) {
    const v1::PredictResponse answer =
        Answer(*clients.personalization, (*tasks)[c.task].task);
    std::printf("task %d (%s): wanted %s, now %s\n", c.task,
                (*tasks)[c.task].task.action.c_str(),
                v1::Adaptation_Name(c.wanted).c_str(),
                v1::Adaptation_Name(answer.adaptation()).c_str());
    learnt += answer.adaptation() == c.wanted;
  }
  int moved = 0;
  for (int i = 0; i < kTrainTasks; ++i) {
    moved +=
        *AdaptationFromProto(
            Answer(*clients.personalization, (*tasks)[i].task).adaptation()) !=
        trained_before[i];
  }
  std::printf(
      "corrections learnt: %d of %d; training tasks whose answer "
      "moved: %d of %d\n",
      learnt, kCorrections, moved, kTrainTasks);
  EXPECT_EQ(learnt, kCorrections);
  EXPECT_LE(moved, kTrainTasks / 10);
}

}  // namespace
}  // namespace taaco
