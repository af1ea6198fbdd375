// Feedback -> datapoints, on small data built here and on the real dataset.
#include "common/core/domain/datapoint_expansion.h"

#include <set>

#include "common/core/domain/dataset_loader.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

Vocabulary States(std::vector<std::string> names) {
  Vocabulary v;
  v.state_variables = std::move(names);
  return v;
}

TaskFeedback Task(std::vector<PreferenceLevel> levels) {
  TaskFeedback feedback;
  feedback.task = {"watering house plants",
                   "maintaining house plants",
                   {"watering can"},
                   {"living room"}};
  feedback.levels = std::move(levels);
  return feedback;
}

constexpr auto T = StateValue::kTrue;
constexpr auto F = StateValue::kFalse;
constexpr auto U = StateValue::kUnknown;

TEST(ExpandForTraining, OneDatapointPerConditionPlusDefault) {
  const Vocabulary v =
      States({"early in the morning", "user is asleep", "weekend"});
  const auto points =
      ExpandForTraining({Task({{Adaptation::kDoLater,
                                {"early in the morning", "user is asleep"},
                                {},
                                {}},
                               {Adaptation::kDoNow, {}, {}, {}}})},
                        v);
  ASSERT_TRUE(points.ok());
  ASSERT_EQ(points->size(), 3u);
  EXPECT_EQ((*points)[0].state, (std::vector<StateValue>{T, U, U}));
  EXPECT_EQ((*points)[0].label, Adaptation::kDoLater);
  EXPECT_EQ((*points)[0].trigger_state, 0);
  EXPECT_EQ((*points)[1].state, (std::vector<StateValue>{U, T, U}));
  EXPECT_EQ((*points)[1].trigger_state, 1);
  EXPECT_EQ((*points)[2].state, (std::vector<StateValue>{F, F, U}));
  EXPECT_EQ((*points)[2].label, Adaptation::kDoNow);
  EXPECT_EQ((*points)[2].trigger_state, -1);
}

TEST(ExpandForTraining, EarlierLevelsConditionsAreFalse) {
  const Vocabulary v =
      States({"user is in a rush", "guests are present", "weekend"});
  const auto points = ExpandForTraining(
      {Task({{Adaptation::kDoNow, {"user is in a rush"}, {}, {}},
             {Adaptation::kNoAction, {"guests are present"}, {}, {}},
             {Adaptation::kRemind, {}, {}, {}}})},
      v);
  ASSERT_TRUE(points.ok());
  ASSERT_EQ(points->size(), 3u);
  EXPECT_EQ((*points)[1].state, (std::vector<StateValue>{F, T, U}));
  EXPECT_EQ((*points)[1].label, Adaptation::kNoAction);
  EXPECT_EQ((*points)[2].state, (std::vector<StateValue>{F, F, U}));
}

TEST(ExpandForTraining, UnknownConditionIsAnError) {
  const auto points =
      ExpandForTraining({Task({{Adaptation::kDoNow, {"full moon"}, {}, {}}})},
                        States({"weekend"}));
  EXPECT_EQ(points.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(points.status().message().find("full moon"), std::string::npos);
}

TEST(CompleteStateUniformly, RespectsKnownValuesAndConflictsAndIsUniform) {
  const Vocabulary v =
      States({"user is asleep", "guests are present", "weekend"});
  const std::vector<StateConflict> conflicts = {
      {"user is asleep", "guests are present"}};
  std::mt19937_64 rng(7);
  std::map<std::vector<StateValue>, int> counts;
  for (int i = 0; i < 6000; ++i) {
    std::vector<StateValue> state = {U, U, F};
    CompleteStateUniformly(state, v, conflicts, rng);
    EXPECT_EQ(state[2], F);
    EXPECT_FALSE(state[0] == T && state[1] == T);
    ++counts[state];
  }
  // Three valid assignments of the first two variables, each ~1/3.
  ASSERT_EQ(counts.size(), 3u);
  for (const auto& [state, count] : counts) EXPECT_NEAR(count, 2000, 200);
}

TEST(ExpandForTesting, SameSeedSameStatesAndLabelsStand) {
  const Vocabulary v = States(
      {"user is asleep", "guests are present", "weekend", "user is in a rush"});
  const std::vector<TaskFeedback> feedback = {
      Task({{Adaptation::kDoLater, {"user is asleep"}, {}, {}},
            {Adaptation::kDoNow, {}, {}, {}}})};
  const auto a = ExpandForTesting(feedback, v, DefaultStateConflicts(), 11);
  const auto b = ExpandForTesting(feedback, v, DefaultStateConflicts(), 11);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  for (size_t i = 0; i < a->size(); ++i) {
    EXPECT_EQ((*a)[i].state, (*b)[i].state);
    for (StateValue value : (*a)[i].state) EXPECT_NE(value, U);
    EXPECT_EQ(ResolveAdaptation(feedback[0], v, (*a)[i].state), (*a)[i].label);
  }
  // Asleep excludes guests and rush.
  EXPECT_EQ((*a)[0].state[1], F);
  EXPECT_EQ((*a)[0].state[3], F);
}

TEST(PublicDataset, DatapointCountsMatchTheReadme) {
  TaacoDataset dataset(ResolveDataDir(""));
  const std::map<std::string, std::pair<int, int>> expected = {
      {"personaA", {86, 105}},
      {"personaB", {80, 102}},
      {"personaC", {74, 93}},
      {"personaD", {80, 102}}};
  for (const auto& [persona, counts] : expected) {
    auto vocabulary = dataset.LoadPersonaVocabulary(persona);
    ASSERT_TRUE(vocabulary.ok()) << vocabulary.status();
    auto feedback = dataset.LoadPersonaFeedback(persona);
    ASSERT_TRUE(feedback.ok()) << feedback.status();
    EXPECT_EQ(static_cast<int>(feedback->size()), counts.first) << persona;
    auto points = ExpandForTraining(*feedback, *vocabulary);
    ASSERT_TRUE(points.ok()) << points.status();
    EXPECT_EQ(static_cast<int>(points->size()), counts.second) << persona;
    EXPECT_GE(vocabulary->TotalConcepts(), 23);
    EXPECT_LE(vocabulary->TotalConcepts(), 27);
    EXPECT_EQ(vocabulary->state_variables.size(), 8u);
  }
}

TEST(PublicDataset, ScoresCoverEveryPersonaPairAndRescale) {
  TaacoDataset dataset(ResolveDataDir(""));
  auto ratings = dataset.LoadRatings();
  ASSERT_TRUE(ratings.ok()) << ratings.status();
  EXPECT_EQ(ratings->size(), 11851u);
  auto table = dataset.LoadScoreTable();
  ASSERT_TRUE(table.ok());
  // Location "closet" was rated twice (4 concepts); the later line wins.
  EXPECT_EQ(table->size(), 11847u);
  EXPECT_EQ(
      table->Find(ComponentType::kObject, "Coffee", "is a perishable item"),
      1.0);
  for (const std::string persona :
       {"personaA", "personaB", "personaC", "personaD"}) {
    auto vocabulary = dataset.LoadPersonaVocabulary(persona);
    auto feedback = dataset.LoadPersonaFeedback(persona);
    ASSERT_TRUE(vocabulary.ok() && feedback.ok());
    for (const TaskFeedback& task : *feedback) {
      for (ComponentType type : kAllComponentTypes) {
        for (const std::string& item : task.task.Items(type)) {
          for (const std::string& c : vocabulary->ConceptsOf(type)) {
            const auto score = table->Find(type, item, c);
            ASSERT_TRUE(score.has_value())
                << persona << " " << item << " / " << c;
            EXPECT_GE(*score, 0.0);
            EXPECT_LE(*score, 1.0);
          }
        }
      }
    }
  }
}

TEST(DatasetParsing, RejectsMalformedInputWithTheLine) {
  auto bad = ParsePreferencesJsonl("{\"action\": \"x\"}\n");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("line 1"), std::string::npos);
  auto ratings =
      ParseRatingsJsonl(ComponentType::kObject,
                        "{\"item\":\"a\",\"concept\":\"b\",\"match\":11}");
  EXPECT_FALSE(ratings.ok());
  EXPECT_FALSE(ParseVocabularyJson("[1,2]").ok());
  auto adaptation = ParseAdaptation("do sometimes");
  EXPECT_FALSE(adaptation.ok());
  EXPECT_EQ(*ParseAdaptation("no action"), Adaptation::kNoAction);
}

}  // namespace
}  // namespace taaco
