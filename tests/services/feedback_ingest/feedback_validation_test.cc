// ValidateFeedback on hand-made requests: a valid one is canonicalized; each
// kind of bad field is INVALID_ARGUMENT naming that field.
#include "services/feedback_ingest/feedback_validation.h"

#include <functional>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/api/limits.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is a fragile object", "can easily hurt someone"};
  vocabulary.state_variables = {"user is asleep", "guests are present"};
  return vocabulary;
}

v1::SubmitFeedbackRequest ValidRequest() {
  v1::SubmitFeedbackRequest request;
  request.set_user_id("u1");
  request.set_client_request_id("r1");
  v1::Task* task = request.mutable_task();
  task->set_action("  washing the Wine Glass ");
  task->set_activity("doing the dishes");
  task->add_objects("Wine Glass");
  task->add_locations("kitchen");
  v1::Preference* asleep = request.add_preferences();
  asleep->set_adaptation(v1::ADAPTATION_DO_LATER);
  asleep->add_conditions(" user is asleep ");
  v1::Preference* otherwise = request.add_preferences();
  otherwise->set_adaptation(v1::ADAPTATION_DO_NOW);
  v1::ConceptRef* why = otherwise->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component("wine  glass");
  why->set_concept_text("Is a fragile object");
  return request;
}

TEST(FeedbackValidationTest, AValidRequestIsCanonicalized) {
  v1::SubmitFeedbackRequest canonical;
  const absl::Status status =
      ValidateFeedback(ValidRequest(), SmallVocabulary(), &canonical);
  ASSERT_TRUE(status.ok()) << status;
  EXPECT_EQ(canonical.task().action(), "washing the Wine Glass");
  EXPECT_EQ(canonical.preferences(0).conditions(0), "user is asleep");
  // Explanations are spelled as in the task and the vocabulary.
  EXPECT_EQ(canonical.preferences(1).explanations(0).component(), "Wine Glass");
  EXPECT_EQ(canonical.preferences(1).explanations(0).concept_text(),
            "is a fragile object");
}

TEST(FeedbackValidationTest, ANewConceptMayBeUsedByTheSameRequest) {
  v1::SubmitFeedbackRequest request = ValidRequest();
  v1::ConceptDefinition* added = request.add_new_concepts();
  added->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  added->set_concept_text("belongs to a set");
  v1::ConceptRef* why = request.mutable_preferences(1)->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component("wine glass");
  why->set_concept_text("belongs to a set");
  v1::SubmitFeedbackRequest canonical;
  EXPECT_TRUE(ValidateFeedback(request, SmallVocabulary(), &canonical).ok());
  const Vocabulary extended = WithNewConcepts(SmallVocabulary(), request);
  EXPECT_EQ(extended.ConceptsOf(ComponentType::kObject).size(), 3u);
  // The same concept again, spelled differently, adds nothing.
  request.mutable_new_concepts(0)->set_concept_text("Belongs to a  set");
  EXPECT_EQ(WithNewConcepts(extended, request)
                .ConceptsOf(ComponentType::kObject)
                .size(),
            3u);
}

struct BadCase {
  std::string expected_field;
  std::function<void(v1::SubmitFeedbackRequest&)> spoil;
};

TEST(FeedbackValidationTest, EachBadFieldIsNamed) {
  const std::vector<BadCase> cases = {
      {"user_id", [](auto& r) { r.clear_user_id(); }},
      {"client_request_id", [](auto& r) { r.clear_client_request_id(); }},
      {"action", [](auto& r) { r.mutable_task()->clear_action(); }},
      {"objects", [](auto& r) { r.mutable_task()->clear_objects(); }},
      {"preferences", [](auto& r) { r.clear_preferences(); }},
      {"preferences[0].adaptation",
       [](auto& r) {
         r.mutable_preferences(0)->set_adaptation(v1::ADAPTATION_UNSPECIFIED);
       }},
      {"preferences[0].conditions[0]",
       [](auto& r) {
         r.mutable_preferences(0)->set_conditions(0, "user is on the moon");
       }},
      {"preferences[0].conditions[1]",
       [](auto& r) {
         r.mutable_preferences(0)->add_conditions("user is asleep");
       }},
      {"preferences[1].explanations[0].component",
       [](auto& r) {
         r.mutable_preferences(1)->mutable_explanations(0)->set_component(
             "teapot");
       }},
      {"preferences[1].explanations[0].component_type",
       [](auto& r) {
         r.mutable_preferences(1)->mutable_explanations(0)->set_component_type(
             v1::COMPONENT_TYPE_UNSPECIFIED);
       }},
      {"preferences[1].explanations[0].concept_text",
       [](auto& r) {
         r.mutable_preferences(1)->mutable_explanations(0)->set_concept_text(
             "is made of cheese");
       }},
      {"new_concepts[0].component_type",
       [](auto& r) { r.add_new_concepts()->set_concept_text("x"); }},
      {"new_concepts[0].concept_text",
       [](auto& r) {
         r.add_new_concepts()->set_component_type(v1::COMPONENT_TYPE_OBJECT);
       }},
      {"preferences",
       [](auto& r) {
         for (int i = 0; i <= limits::kPreferenceLevels; ++i) {
           r.add_preferences()->set_adaptation(v1::ADAPTATION_REMIND);
         }
       }},
  };
  for (const BadCase& bad : cases) {
    SCOPED_TRACE(bad.expected_field);
    v1::SubmitFeedbackRequest request = ValidRequest();
    bad.spoil(request);
    v1::SubmitFeedbackRequest canonical;
    const absl::Status status =
        ValidateFeedback(request, SmallVocabulary(), &canonical);
    ASSERT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
    EXPECT_TRUE(
        absl::StartsWith(status.message(), bad.expected_field + ":") ||
        absl::StartsWith(status.message(), "task." + bad.expected_field + ":"))
        << status.message();
  }
}

}  // namespace
}  // namespace taaco
