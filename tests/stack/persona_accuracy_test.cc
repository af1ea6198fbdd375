// A persona's 40 tasks through the deployed path (ImportPersona, the
// retrain feedback-ingest triggers, PredictBatch over the held-out tasks)
// predict like the core library trained on the same split. ctest label
// "accuracy": it trains full-size models, so sanitizer runs leave it out
// (.ci/run); the smaller end-to-end tests cover the same code there.
#include <iostream>
#include <string>
#include <vector>

#include "common/api/proto_conversion.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::TaacoStack;
using ::taaco::testing::WaitForModel;

TEST(PersonaAccuracyTest, ImportedPersonaPredictsHeldOutTasksLikeTheCoreModel) {
  std::unique_ptr<TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/true);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  const std::string persona_dir = ResolveDataDir("") + "/personas/personaA";
  const std::string preferences =
      *ReadFileToString(persona_dir + "/preferences.jsonl");
  const std::string concepts =
      *ReadFileToString(persona_dir + "/all_concepts.json");
  constexpr int kTrainTasks = 40;
  {
    v1::ImportPersonaRequest request;
    request.set_user_id("person-a");
    request.set_preferences_jsonl(preferences);
    request.set_all_concepts_json(concepts);
    request.set_max_tasks(kTrainTasks);
    grpc::ClientContext context;
    v1::ImportPersonaResponse response;
    ASSERT_TRUE(
        clients.feedback->ImportPersona(&context, request, &response).ok());
    EXPECT_EQ(response.imported(), kTrainTasks);
  }
  absl::StatusOr<v1::ModelInfo> info =
      WaitForModel(*clients.personalization, "person-a", kTrainTasks);
  ASSERT_TRUE(info.ok()) << info.status();

  // The same split trained in-process by the core library, as taaco-eval does.
  const std::vector<TaskFeedback> tasks = *ParsePreferencesJsonl(preferences);
  const Vocabulary vocabulary = *ParseVocabularyJson(concepts);
  const std::vector<TaskFeedback> train(tasks.begin(),
                                        tasks.begin() + kTrainTasks);
  const std::vector<TaskFeedback> test(tasks.begin() + kTrainTasks,
                                       tasks.end());
  const std::vector<Datapoint> test_points =
      *ExpandForTesting(test, vocabulary, DefaultStateConflicts(), 3);
  const HashedNgramEmbedder embedder;
  std::unique_ptr<ModelTrainer> trainer =
      *ModelTrainer::Create(ModelConfig::Default(), vocabulary, embedder);
  const ConceptScoreTable scores =
      *TaacoDataset(ResolveDataDir("")).LoadScoreTable();
  ASSERT_TRUE(
      trainer->Train(*ExpandForTraining(train, vocabulary), scores).ok());
  std::unique_ptr<const ServedModel> local =
      *ServedModel::FromSnapshot(trainer->snapshot(), &embedder);

  v1::PredictBatchRequest batch;
  batch.set_user_id("person-a");
  for (const Datapoint& point : test_points) {
    v1::PredictItem* item = batch.add_items();
    *item->mutable_task() = TaskToProto(point.task);
    for (size_t s = 0; s < point.state.size(); ++s) {
      v1::StateVariable* variable = item->mutable_state()->add_variables();
      variable->set_name(vocabulary.state_variables[s]);
      variable->set_value(point.state[s] == StateValue::kTrue);
    }
  }
  grpc::ClientContext context;
  context.set_deadline(In(60));
  v1::PredictBatchResponse predictions;
  ASSERT_TRUE(
      clients.personalization->PredictBatch(&context, batch, &predictions)
          .ok());
  ASSERT_EQ(predictions.responses_size(), static_cast<int>(test_points.size()));
  int service_correct = 0, local_correct = 0, agree = 0;
  for (size_t i = 0; i < test_points.size(); ++i) {
    const v1::PredictResponse& answer = predictions.responses(i);
    absl::StatusOr<Prediction> expected =
        local->Predict(test_points[i].task, test_points[i].state, scores);
    ASSERT_TRUE(expected.ok());
    service_correct +=
        answer.adaptation() == AdaptationToProto(test_points[i].label);
    local_correct += expected->adaptation == test_points[i].label;
    agree += answer.adaptation() == AdaptationToProto(expected->adaptation);
    EXPECT_EQ(answer.model_version(), info->model_version());
    EXPECT_FALSE(answer.used_estimated_scores());  // every pair was imported
    ASSERT_GE(answer.explanations_size(), 1);
    EXPECT_FALSE(answer.explanations(0).sentence().empty());
  }
  const double service_accuracy =
      static_cast<double>(service_correct) / test_points.size();
  const double local_accuracy =
      static_cast<double>(local_correct) / test_points.size();
  std::cout << "held-out accuracy: service " << service_accuracy
            << ", core library " << local_accuracy << ", agreement " << agree
            << "/" << test_points.size() << "\n";
  EXPECT_NEAR(service_accuracy, local_accuracy, 0.03);
  EXPECT_GE(agree, static_cast<int>(0.95 * test_points.size()));
  EXPECT_GT(service_accuracy, 0.55);
}

}  // namespace
}  // namespace taaco
