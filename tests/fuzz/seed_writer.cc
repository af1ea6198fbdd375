// Writes the seed corpora of the fuzzers (tests/fuzz/corpus/<target>/):
// small valid inputs of each kind, built here rather than copied from the
// dataset, from which the fuzzers mutate. Run from the repository root:
//   build-asan/bin/fuzz_seed_writer tests/fuzz/corpus
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "taaco/v1/concept_scoring.pb.h"
#include "taaco/v1/feedback_ingest.pb.h"
#include "taaco/v1/personalization.pb.h"

namespace {

using namespace taaco;  // NOLINT: a tool's one file

std::filesystem::path root;

void Write(const std::string& target, const std::string& name,
           const std::string& bytes) {
  const std::filesystem::path dir = root / target;
  std::filesystem::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

// For the RPC fuzzers: the method's index, then its request.
void WriteRequest(const std::string& target, int method,
                  const google::protobuf::Message& request) {
  Write(
      target, absl::StrCat("method", method),
      std::string(1, static_cast<char>(method)) + request.SerializeAsString());
}

constexpr char kPreferences[] =
    R"({"action": "sharpening the knife", "activity": "cooking", "object": ["knife"], "location": ["kitchen"], "preferences": [{"action": "do later", "conditions": ["user is asleep"], "explanations": [["object", "knife", "is sharp"]], "explanations_opposing": []}, {"action": "remind", "conditions": [], "explanations": [["action", "sharpening the knife", "is noisy"]], "explanations_opposing": [["location", "kitchen", "is outdoors"]]}]})"
    "\n"
    R"({"action": "watering plants", "activity": "gardening", "object": ["can", "plants"], "location": ["garden"], "preferences": [{"action": "do now", "conditions": [], "explanations": [], "explanations_opposing": []}]})"
    "\n";

constexpr char kVocabulary[] =
    R"({"input": {"action": ["is noisy"], "activity": ["is a chore"], "object": ["is sharp", "is fragile"], "location": ["is outdoors"]}, "context": ["user is asleep", "guests are present"], "output": ["do_now", "do_later", "remind", "no_action"]})";

v1::Task SeedTask() {
  v1::Task task;
  task.set_action("handling the knife");
  task.set_activity("tidying up");
  task.add_objects("knife");
  task.add_locations("kitchen");
  return task;
}

v1::SubmitFeedbackRequest SeedFeedback() {
  v1::SubmitFeedbackRequest request;
  request.set_user_id("trained-user");
  request.set_client_request_id("seed-request");
  *request.mutable_task() = SeedTask();
  v1::Preference* level = request.add_preferences();
  level->set_adaptation(v1::ADAPTATION_DO_LATER);
  level->add_conditions("user is asleep");
  v1::ConceptRef* why = level->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component("knife");
  why->set_concept_text("is sharp");
  request.add_preferences()->set_adaptation(v1::ADAPTATION_REMIND);
  v1::ConceptDefinition* added = request.add_new_concepts();
  added->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  added->set_concept_text("is heavy");
  return request;
}

}  // namespace

int main(int argc, char** argv) {
  root = argc > 1 ? argv[1] : "tests/fuzz/corpus";
  Write("preferences_jsonl", "two_tasks", kPreferences);
  Write("vocabulary_json", "small", kVocabulary);
  for (const char* answer : {"7", "Rating: 3", "8/10", "I'd say 6 out of 10.",
                             "On a scale of 1 to 10, 9."}) {
    Write("rating", absl::StrCat("answer", std::string(answer).size()), answer);
  }
  Write(
      "openai_reply", "chat",
      R"({"choices":[{"index":0,"message":{"role":"assistant","content":"7"}}]})");
  Write(
      "openai_reply", "embeddings",
      R"({"data":[{"index":0,"embedding":[0.6,0.8]},{"index":1,"embedding":[1,0]}]})");

  // A tiny model: the blob's structure, not its size, is what is fuzzed.
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {"is sharp"};
  vocabulary.concepts[static_cast<int>(ComponentType::kLocation)] = {
      "is outdoors"};
  vocabulary.state_variables = {"user is asleep"};
  ModelConfig config;
  config.part_width = 4;
  config.heads = 1;
  config.layers = 2;
  config.ff_width = 8;
  const HashedNgramEmbedder embedder;
  // The model_blob fuzzer makes the header itself: its seeds are payloads.
  const std::string blob =
      (*ModelTrainer::Create(config, vocabulary, embedder))->Serialize();
  Write("model_blob", "tiny", blob.substr(28));

  Write("feedback_validation", "two_levels",
        SeedFeedback().SerializeAsString());

  v1::ScoreRequest score;
  v1::ScoreQuery* query = score.add_queries();
  query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  query->set_component("knife");
  query->set_concept_text("is sharp");
  WriteRequest("concept_scoring_rpc", 0, score);
  v1::EmbedRequest embed;
  embed.add_texts("is sharp");
  WriteRequest("concept_scoring_rpc", 1, embed);
  v1::ImportScoresRequest import;
  import.set_scorer("curated");
  v1::ScoreRecord* record = import.add_records();
  record->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  record->set_component("knife");
  record->set_concept_text("is sharp");
  record->set_rating(9);
  WriteRequest("concept_scoring_rpc", 2, import);
  WriteRequest("concept_scoring_rpc", 3, v1::GetStatsRequest());

  WriteRequest("feedback_ingest_rpc", 0, SeedFeedback());
  v1::ListFeedbackRequest list;
  list.set_user_id("trained-user");
  list.set_page_size(2);
  WriteRequest("feedback_ingest_rpc", 1, list);
  v1::GetFeedbackRequest get;
  get.set_user_id("trained-user");
  get.set_feedback_id("fb_0000000000000001");
  WriteRequest("feedback_ingest_rpc", 2, get);
  v1::DeleteFeedbackRequest remove;
  remove.set_user_id("trained-user");
  remove.set_feedback_id("fb_0000000000000001");
  WriteRequest("feedback_ingest_rpc", 3, remove);
  v1::DeleteUserRequest delete_user;
  delete_user.set_user_id("someone-else");
  WriteRequest("feedback_ingest_rpc", 4, delete_user);
  v1::AddConceptRequest add;
  add.set_user_id("trained-user");
  add.mutable_definition()->set_component_type(v1::COMPONENT_TYPE_ACTION);
  add.mutable_definition()->set_concept_text("is tiring");
  WriteRequest("feedback_ingest_rpc", 5, add);
  v1::GetVocabularyRequest vocabulary_request;
  vocabulary_request.set_user_id("trained-user");
  WriteRequest("feedback_ingest_rpc", 6, vocabulary_request);
  v1::ImportPersonaRequest persona;
  persona.set_user_id("imported");
  persona.set_preferences_jsonl(kPreferences);
  persona.set_all_concepts_json(kVocabulary);
  WriteRequest("feedback_ingest_rpc", 7, persona);

  v1::PredictRequest predict;
  predict.set_user_id("trained-user");
  *predict.mutable_task() = SeedTask();
  v1::StateVariable* fact = predict.mutable_state()->add_variables();
  fact->set_name("user is asleep");
  fact->set_value(true);
  predict.set_num_explanations(2);
  WriteRequest("personalization_rpc", 0, predict);
  v1::PredictBatchRequest batch;
  batch.set_user_id("trained-user");
  *batch.add_items()->mutable_task() = SeedTask();
  WriteRequest("personalization_rpc", 1, batch);
  v1::TrainRequest train;
  train.set_user_id("nobody");
  train.set_wait(true);
  WriteRequest("personalization_rpc", 2, train);
  v1::GetModelInfoRequest info;
  info.set_user_id("trained-user");
  WriteRequest("personalization_rpc", 3, info);
  v1::DeleteModelRequest delete_model;
  delete_model.set_user_id("nobody");
  WriteRequest("personalization_rpc", 4, delete_model);
  v1::RollbackModelRequest rollback;
  rollback.set_user_id("trained-user");
  rollback.set_version(1);
  WriteRequest("personalization_rpc", 8, rollback);
  v1::UnpinModelRequest unpin;
  unpin.set_user_id("trained-user");
  unpin.set_wait(true);
  WriteRequest("personalization_rpc", 9, unpin);
  return 0;
}
