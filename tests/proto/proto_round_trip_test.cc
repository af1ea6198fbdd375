// Every request type of taaco.v1 builds, serializes and parses back equal.
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.pb.h"
#include "taaco/v1/feedback_ingest.pb.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {
namespace {

using google::protobuf::Message;
using google::protobuf::util::MessageDifferencer;

void FillTask(v1::Task* task) {
  task->set_action("drilling a hole in the wall");
  task->set_activity("home repair");
  task->add_objects("electric drill");
  task->add_objects("wall anchor");
  task->add_locations("living room");
}

void FillState(v1::WorldState* state) {
  auto* asleep = state->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(true);
}

void FillRef(v1::ConceptRef* ref) {
  ref->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  ref->set_component("electric drill");
  ref->set_concept_text("can easily hurt someone without intending to");
}

template <typename M>
void ExpectRoundTrip(const M& message) {
  const std::string bytes = message.SerializeAsString();
  // Only a message with no fields set may serialize to nothing.
  EXPECT_EQ(bytes.empty(), message.ByteSizeLong() == 0);
  M parsed;
  ASSERT_TRUE(parsed.ParseFromString(bytes));
  EXPECT_TRUE(MessageDifferencer::Equals(message, parsed))
      << M::descriptor()->full_name();
}

TEST(ProtoRoundTrip, ConceptScoringRequests) {
  v1::ScoreRequest score;
  auto* query = score.add_queries();
  query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  query->set_component("coffee");
  query->set_concept_text("is a perishable item");
  score.set_cache_only(true);
  ExpectRoundTrip(score);
  v1::EmbedRequest embed;
  embed.add_texts("is a fragile object");
  ExpectRoundTrip(embed);
  v1::ImportScoresRequest import;
  import.set_scorer("gpt-4 (dataset)");
  auto* record = import.add_records();
  record->set_component_type(v1::COMPONENT_TYPE_ACTION);
  record->set_component("making coffee");
  record->set_concept_text("is fun to do");
  record->set_rating(7);
  ExpectRoundTrip(import);
  v1::GetStatsRequest stats;
  ExpectRoundTrip(stats);
}

TEST(ProtoRoundTrip, PersonalizationRequests) {
  v1::PredictRequest predict;
  predict.set_user_id("personaA");
  FillTask(predict.mutable_task());
  FillState(predict.mutable_state());
  predict.set_num_explanations(3);
  ExpectRoundTrip(predict);
  v1::PredictBatchRequest batch;
  batch.set_user_id("personaA");
  FillTask(batch.add_items()->mutable_task());
  FillState(batch.mutable_items(0)->mutable_state());
  ExpectRoundTrip(batch);
  v1::TrainRequest train;
  train.set_user_id("personaA");
  train.set_wait(true);
  ExpectRoundTrip(train);
  v1::GetModelInfoRequest info;
  info.set_user_id("personaA");
  ExpectRoundTrip(info);
  v1::DeleteModelRequest del;
  del.set_user_id("personaA");
  ExpectRoundTrip(del);
  v1::PredictResponse response;
  response.set_adaptation(v1::ADAPTATION_REMIND);
  auto* explanation = response.add_explanations();
  FillRef(explanation->mutable_concept_ref());
  explanation->set_probability(0.42);
  ExpectRoundTrip(response);
}

TEST(ProtoRoundTrip, FeedbackIngestRequests) {
  v1::SubmitFeedbackRequest submit;
  submit.set_user_id("personaA");
  submit.set_client_request_id("app-1234");
  FillTask(submit.mutable_task());
  auto* level = submit.add_preferences();
  level->set_adaptation(v1::ADAPTATION_DO_LATER);
  level->add_conditions("user is asleep");
  FillRef(level->add_explanations());
  auto* fallback = submit.add_preferences();
  fallback->set_adaptation(v1::ADAPTATION_DO_NOW);
  FillRef(fallback->add_opposing_explanations());
  auto* definition = submit.add_new_concepts();
  definition->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  definition->set_concept_text("is loud");
  ExpectRoundTrip(submit);
  v1::ListFeedbackRequest list;
  list.set_user_id("personaA");
  list.set_page_size(50);
  list.set_page_token("abc");
  ExpectRoundTrip(list);
  v1::GetFeedbackRequest get;
  get.set_user_id("personaA");
  get.set_feedback_id("f1");
  ExpectRoundTrip(get);
  v1::DeleteFeedbackRequest del;
  del.set_user_id("personaA");
  del.set_feedback_id("f1");
  ExpectRoundTrip(del);
  v1::DeleteUserRequest del_user;
  del_user.set_user_id("personaA");
  ExpectRoundTrip(del_user);
  v1::AddConceptRequest add;
  add.set_user_id("personaA");
  *add.mutable_definition() = *definition;
  ExpectRoundTrip(add);
  v1::GetVocabularyRequest vocabulary;
  vocabulary.set_user_id("personaA");
  ExpectRoundTrip(vocabulary);
  v1::ImportPersonaRequest import;
  import.set_user_id("personaA");
  import.set_preferences_jsonl("{}\n");
  import.set_max_tasks(40);
  ExpectRoundTrip(import);
}

TEST(ProtoRoundTrip, ParsingGarbageFails) {
  v1::SubmitFeedbackRequest request;
  EXPECT_FALSE(request.ParseFromString(std::string("\xff\xff\xff\xff", 4)));
}

}  // namespace
}  // namespace taaco
