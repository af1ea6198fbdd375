// The llm_fewshot condition end to end against a fake OpenAI-compatible
// server: prompts carry the training history and the test situation (never
// the answer), and answers are parsed and scored.
#include "absl/strings/match.h"
#include "common/core/domain/dataset_loader.h"
#include "common/testing/fake_llm_server.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tools/eval/evaluation_runner.h"
#include "tools/eval/llm_fewshot_baseline.h"

namespace taaco::eval {
namespace {

using ::taaco::testing::FakeLlmServer;
using ::taaco::testing::FakeReply;

TEST(LlmFewShotTest, ParsesAdaptationAndReason) {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is sharp", "is fragile"};
  vocabulary.state_variables = {"user is asleep", "weekend"};
  Task task{"cutting vegetables", "cooking", {"knife", "board"}, {"kitchen"}};
  OpenAiClient client(OpenAiClientOptions{});
  LlmFewShotBaseline baseline(&client, vocabulary, {});
  absl::StatusOr<LlmFewShotBaseline::Decision> concept_reason =
      baseline.ParseAnswer(
          "adaptation: No Action\nreason: object \"knife\" is sharp", task);
  ASSERT_TRUE(concept_reason.ok());
  EXPECT_EQ(concept_reason->adaptation, Adaptation::kNoAction);
  ASSERT_TRUE(concept_reason->explanation.has_value());
  EXPECT_EQ(concept_reason->explanation->pair.item, "knife");
  EXPECT_EQ(concept_reason->explanation->pair.concept_text, "is sharp");
  absl::StatusOr<LlmFewShotBaseline::Decision> state_reason =
      baseline.ParseAnswer("Adaptation: remind\nReason: state user is asleep",
                           task);
  ASSERT_TRUE(state_reason.ok());
  EXPECT_EQ(state_reason->adaptation, Adaptation::kRemind);
  ASSERT_TRUE(state_reason->explanation.has_value());
  EXPECT_TRUE(state_reason->explanation->is_state);
  EXPECT_FALSE(baseline.ParseAnswer("I am not sure.", task).ok());
}

TEST(LlmFewShotTest, RunsTheConditionAndScoresItsAnswers) {
  // The fake always says "remind", so the condition's accuracy must be the
  // share of test datapoints whose truth is remind.
  FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    return FakeReply::Chat("adaptation: remind\nreason: state user is asleep");
  });
  ASSERT_TRUE(llm.Start().ok());
  EvalOptions options;
  options.data_dir = ResolveDataDir("");
  options.personas = {"personaA"};
  options.train_sizes = {10};
  options.folds = 1;
  options.conditions = {"llm_fewshot"};
  options.llm_base_url = llm.base_url();
  options.llm_model = "fake";
  absl::StatusOr<EvalResult> result = RunEvaluation(options);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->runs.size(), 1u);
  const RunRecord& run = result->runs[0];
  int reminds = 0;
  for (const Outcome& outcome : run.outcomes) {
    reminds += outcome.truth == Adaptation::kRemind ? 1 : 0;
    EXPECT_EQ(outcome.predicted, Adaptation::kRemind);
  }
  EXPECT_DOUBLE_EQ(run.metrics.accuracy,
                   static_cast<double>(reminds) / run.outcomes.size());
  EXPECT_EQ(llm.requests(), static_cast<int64_t>(run.outcomes.size()));

  // The prompt holds the training history (fold 0 trains on tasks 2, 3, ...)
  // and a test task, and no answer.
  const std::vector<TaskFeedback> tasks =
      *TaacoDataset(options.data_dir).LoadPersonaFeedback("personaA");
  const std::string prompt = llm.prompts().at(0);
  EXPECT_TRUE(absl::StrContains(prompt, tasks[1].task.action));
  EXPECT_TRUE(
      absl::StrContains(prompt, tasks[0].task.action));  // the first test task
  EXPECT_TRUE(absl::StrContains(prompt, "World state:"));
  EXPECT_FALSE(
      absl::StrContains(prompt, tasks[15].task.action));  // beyond N=10
}

}  // namespace
}  // namespace taaco::eval
