#include "common/api/request_validation.h"

#include <cmath>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

v1::Task GoodTask() {
  v1::Task task;
  task.set_action("sharpening the knife");
  task.set_activity("cooking");
  task.add_objects("knife");
  task.add_locations("kitchen");
  return task;
}

void ExpectInvalid(const absl::Status& status, const std::string& field) {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_TRUE(absl::StartsWith(status.message(), field + ": "))
      << status.message();
}

TEST(RequestValidationTest, TasksWithinTheLimitsPass) {
  v1::Task task = GoodTask();
  for (int i = 1; i < limits::kItemsPerComponentType; ++i) {
    task.add_objects(absl::StrCat("object ", i));
  }
  EXPECT_TRUE(ValidateTask(task, "task").ok());
}

// Each text at its limit, made distinct by its first characters.
std::string LongestText(int index) {
  std::string text = absl::StrCat(index, " ");
  text.resize(limits::kTextBytes, 'x');
  return text;
}

TEST(RequestValidationTest, TheLargestLegalPredictFitsItsRequestLimit) {
  v1::PredictRequest request;
  request.set_user_id(std::string(limits::kIdBytes, 'u'));
  request.mutable_task()->set_action(LongestText(0));
  request.mutable_task()->set_activity(LongestText(1));
  for (int i = 0; i < limits::kItemsPerComponentType; ++i) {
    request.mutable_task()->add_objects(LongestText(100 + i));
    request.mutable_task()->add_locations(LongestText(200 + i));
  }
  for (int i = 0; i < limits::kStateVariables; ++i) {
    v1::StateVariable* variable = request.mutable_state()->add_variables();
    variable->set_name(LongestText(300 + i));
    variable->set_value(true);
  }
  request.set_num_explanations(limits::kExplanations);
  request.set_confidence_floor(0.5);
  ASSERT_TRUE(ValidateId(request.user_id(), "user_id").ok());
  ASSERT_TRUE(ValidateTask(request.task(), "task").ok());
  ASSERT_TRUE(ValidateWorldState(request.state(), "state").ok());
  EXPECT_LT(request.ByteSizeLong(), limits::kPredictRequestBytes * 2 / 3);
}

TEST(RequestValidationTest, EachTaskFieldIsNamedWhenWrong) {
  v1::Task task = GoodTask();
  task.set_action("   ");
  ExpectInvalid(ValidateTask(task, "items[3].task"), "items[3].task.action");
  task = GoodTask();
  task.set_activity(std::string(limits::kTextBytes + 1, 'a'));
  ExpectInvalid(ValidateTask(task, "task"), "task.activity");
  task = GoodTask();
  task.clear_locations();
  ExpectInvalid(ValidateTask(task, "task"), "task.locations");
  task = GoodTask();
  task.add_objects("");
  ExpectInvalid(ValidateTask(task, "task"), "task.objects[1]");
}

// 12,000 copies of one object: refused for the count, before anything
// looks at them one by one.
TEST(RequestValidationTest, TooManyOrRepeatedItemsAreRefused) {
  v1::Task task = GoodTask();
  for (int i = 0; i < 12000; ++i) task.add_objects("knife");
  const absl::Status many = ValidateTask(task, "task");
  ExpectInvalid(many, "task.objects");
  EXPECT_TRUE(absl::StrContains(many.message(), "at most 32")) << many;

  task = GoodTask();
  task.add_locations("Kitchen ");  // the same item once normalized
  const absl::Status twice = ValidateTask(task, "task");
  ExpectInvalid(twice, "task.locations[1]");
  EXPECT_TRUE(absl::StrContains(twice.message(), "listed twice")) << twice;
}

TEST(RequestValidationTest, WorldStatesAreBoundedAndNamed) {
  v1::WorldState state;
  state.add_variables()->set_name("user is asleep");
  EXPECT_TRUE(ValidateWorldState(state, "").ok());
  state.add_variables()->set_name("");
  ExpectInvalid(ValidateWorldState(state, ""), "state.variables[1].name");
  state.Clear();
  for (int i = 0; i <= limits::kStateVariables; ++i) {
    state.add_variables()->set_name(absl::StrCat("fact ", i));
  }
  ExpectInvalid(ValidateWorldState(state, ""), "state.variables");
}

TEST(RequestValidationTest, VocabulariesAreBoundedAndHoldNoDuplicates) {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is sharp", "is fragile"};
  vocabulary.state_variables = {"user is asleep"};
  EXPECT_TRUE(ValidateVocabulary(vocabulary, "vocabulary").ok());

  Vocabulary twice = vocabulary;
  twice.concepts[static_cast<int>(ComponentType::kObject)].push_back(
      "Is  Sharp");
  ExpectInvalid(ValidateVocabulary(twice, "all_concepts_json"),
                "all_concepts_json.object_concepts[2]");

  Vocabulary large = vocabulary;
  for (int i = 0; i < limits::kConceptsPerVocabulary; ++i) {
    large.concepts[static_cast<int>(ComponentType::kAction)].push_back(
        absl::StrCat("concept ", i));
  }
  ExpectInvalid(ValidateVocabulary(large, "vocabulary"), "vocabulary");

  Vocabulary many_states = vocabulary;
  for (int i = 0; i < limits::kStateVariables; ++i) {
    many_states.state_variables.push_back(absl::StrCat("fact ", i));
  }
  ExpectInvalid(ValidateVocabulary(many_states, "vocabulary"), "vocabulary");
}

TEST(RequestValidationTest, IdsAndExplanationCounts) {
  ExpectInvalid(ValidateId("", "user_id"), "user_id");
  ExpectInvalid(ValidateId(std::string(limits::kIdBytes + 1, 'u'), "user_id"),
                "user_id");
  ExpectInvalid(ValidateId("bad\nid", "client_request_id"),
                "client_request_id");
  EXPECT_TRUE(ValidateId("demo-personaA", "user_id").ok());
  EXPECT_TRUE(ValidateNumExplanations(0, "num_explanations").ok());
  ExpectInvalid(ValidateNumExplanations(-1, "num_explanations"),
                "num_explanations");
  ExpectInvalid(
      ValidateNumExplanations(limits::kExplanations + 1, "num_explanations"),
      "num_explanations");
}

// <OUT>, a token per (item, concept of its type), one per state variable.
TEST(RequestValidationTest, PredictionTokensCountEveryPairAndFact) {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kAction)] = {"a", "b"};
  vocabulary.concepts[static_cast<int>(ComponentType::kActivity)] = {"c"};
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {"d", "e",
                                                                   "f"};
  vocabulary.concepts[static_cast<int>(ComponentType::kLocation)] = {"g"};
  vocabulary.state_variables = {"s1", "s2"};
  v1::Task task = GoodTask();
  task.add_objects("fork");
  EXPECT_EQ(PredictionTokens(task, vocabulary), 1 + 2 + 1 + 2 * 3 + 1 + 2);
}

TEST(RequestValidationTest, ConfidenceFloorsAreProbabilities) {
  for (double floor : {0.0, 0.5, 1.0}) {
    EXPECT_TRUE(ValidateConfidenceFloor(floor, "confidence_floor").ok());
  }
  for (double floor : {-0.01, 1.01, std::nan(""), HUGE_VAL}) {
    const absl::Status status =
        ValidateConfidenceFloor(floor, "confidence_floor");
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << floor;
    EXPECT_TRUE(absl::StartsWith(status.message(), "confidence_floor:"))
        << status.message();
  }
}

v1::ScoreQuery Query(v1::ComponentType type, const std::string& component,
                     const std::string& concept_text) {
  v1::ScoreQuery query;
  query.set_component_type(type);
  query.set_component(component);
  query.set_concept_text(concept_text);
  return query;
}

TEST(RequestValidationTest, ScoreQueriesComeBackNormalizedInOrder) {
  v1::ScoreRequest request;
  *request.add_queries() =
      Query(v1::COMPONENT_TYPE_OBJECT, "  Coffee  Mug ", "Is Fragile");
  *request.add_queries() =
      Query(v1::COMPONENT_TYPE_LOCATION, "kitchen", "is a room");
  absl::StatusOr<std::vector<ConceptPair>> pairs =
      ValidateScoreQueries(request.queries());
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 2u);
  EXPECT_EQ((*pairs)[0],
            (ConceptPair{ComponentType::kObject, "coffee mug", "is fragile"}));
  EXPECT_EQ((*pairs)[1].type, ComponentType::kLocation);
}

TEST(RequestValidationTest, EachScoreQueryFieldIsNamedWhenWrong) {
  v1::ScoreRequest request;
  ExpectInvalid(ValidateScoreQueries(request.queries()).status(), "queries");
  for (int i = 0; i <= limits::kScoreQueries; ++i) {
    *request.add_queries() = Query(v1::COMPONENT_TYPE_OBJECT, "mug", "x");
  }
  ExpectInvalid(ValidateScoreQueries(request.queries()).status(), "queries");
  request.clear_queries();
  *request.add_queries() = Query(v1::COMPONENT_TYPE_OBJECT, "mug", "x");
  *request.add_queries() = Query(v1::COMPONENT_TYPE_UNSPECIFIED, "mug", "x");
  ExpectInvalid(ValidateScoreQueries(request.queries()).status(),
                "queries[1].component_type");
  *request.mutable_queries(1) = Query(v1::COMPONENT_TYPE_OBJECT, " ", "x");
  ExpectInvalid(ValidateScoreQueries(request.queries()).status(),
                "queries[1].component");
  *request.mutable_queries(1) = Query(v1::COMPONENT_TYPE_OBJECT, "mug",
                                      std::string(limits::kTextBytes + 1, 'a'));
  ExpectInvalid(ValidateScoreQueries(request.queries()).status(),
                "queries[1].concept_text");
}

TEST(RequestValidationTest, EmbedTextsAreCountedAndEachIsNamed) {
  v1::EmbedRequest request;
  ExpectInvalid(ValidateEmbedTexts(request.texts()), "texts");
  request.add_texts("is fragile");
  EXPECT_TRUE(ValidateEmbedTexts(request.texts()).ok());
  request.add_texts("\t ");
  ExpectInvalid(ValidateEmbedTexts(request.texts()), "texts[1]");
}

TEST(RequestValidationTest, ScoreRecordsNeedARatingFromOneToTen) {
  v1::ImportScoresRequest request;
  ExpectInvalid(ValidateScoreRecords(request.records()).status(), "records");
  v1::ScoreRecord* record = request.add_records();
  record->set_component_type(v1::COMPONENT_TYPE_ACTION);
  record->set_component("Chopping");
  record->set_concept_text("is dangerous");
  record->set_rating(10);
  absl::StatusOr<std::vector<ConceptPair>> pairs =
      ValidateScoreRecords(request.records());
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  EXPECT_EQ((*pairs)[0].item, "chopping");
  for (int rating : {0, 11, -3}) {
    record->set_rating(rating);
    ExpectInvalid(ValidateScoreRecords(request.records()).status(),
                  "records[0].rating");
  }
  record->set_rating(5);
  record->set_concept_text("");
  ExpectInvalid(ValidateScoreRecords(request.records()).status(),
                "records[0].concept_text");
}

}  // namespace
}  // namespace taaco
