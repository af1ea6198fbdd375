// One libFuzzer target per parser of outside bytes, selected at build time
// by TAACO_FUZZ_TARGET (see CMakeLists.txt): each must reject what it does
// not understand with a status, never crash, leak or hit undefined
// behaviour, and take time linear in its input.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/model/model_blob.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/llm/openai_client.h"
#include "common/util/fnv_hash.h"
#include "services/concept_scoring/rating_parser.h"
#include "services/feedback_ingest/feedback_validation.h"

namespace {

using namespace taaco;  // NOLINT: a fuzzer's one file

[[maybe_unused]] Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kAction)] = {"is noisy"};
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is sharp", "is fragile"};
  vocabulary.concepts[static_cast<int>(ComponentType::kLocation)] = {
      "is outdoors"};
  vocabulary.state_variables = {"user is asleep", "guests are present"};
  return vocabulary;
}

void FuzzOne(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
#if defined(TAACO_FUZZ_PREFERENCES_JSONL)
  absl::StatusOr<std::vector<TaskFeedback>> tasks = ParsePreferencesJsonl(text);
  if (tasks.ok()) {
    for (const TaskFeedback& task : *tasks) {
      v1::SubmitFeedbackRequest request;
      request.set_user_id("u");
      request.set_client_request_id("r");
      TaskFeedbackToProto(task, request.mutable_task(),
                          request.mutable_preferences());
      v1::SubmitFeedbackRequest canonical;
      (void)ValidateFeedback(request, SmallVocabulary(), &canonical);
    }
  }
#elif defined(TAACO_FUZZ_VOCABULARY_JSON)
  absl::StatusOr<Vocabulary> vocabulary = ParseVocabularyJson(text);
  if (vocabulary.ok()) (void)ValidateVocabulary(*vocabulary, "vocabulary");
#elif defined(TAACO_FUZZ_RATING)
  (void)ParseRating(text);
#elif defined(TAACO_FUZZ_OPENAI_REPLY)
  (void)OpenAiClient::ParseCompletion(text);
  (void)OpenAiClient::ParseEmbeddings(text, size == 0 ? 1 : data[0] % 4 + 1);
#elif defined(TAACO_FUZZ_MODEL_BLOB)
  // The input is a blob's payload: the header (magic, version, size,
  // checksum) is made for it, so that mutations reach the structure behind
  // the checksum instead of failing it.
  std::string blob = "TAACOMDL";
  auto append = [&blob](uint64_t value, int bytes) {
    for (int i = 0; i < bytes; ++i)
      blob.push_back(static_cast<char>(value >> (8 * i)));
  };
  append(kModelBlobVersion, 4);
  append(text.size(), 8);
  append(Fnv1a64(text), 8);
  blob += text;
  static const HashedNgramEmbedder embedder;
  absl::StatusOr<std::unique_ptr<const ServedModel>> model =
      ServedModel::Load(blob, &embedder);
  if (model.ok()) {
    // A blob that loads must also answer (or refuse) a prediction.
    Task task;
    task.action = "handling the knife";
    task.activity = "tidying up";
    task.objects = {"knife"};
    task.locations = {"kitchen"};
    const std::vector<StateValue> state(
        (*model)->vocabulary().state_variables.size(), StateValue::kTrue);
    const std::vector<double> scores((*model)->RequiredScores(task).size(),
                                     0.5);
    (void)(*model)->Predict(task, state, scores, 3);
  }
#elif defined(TAACO_FUZZ_FEEDBACK_VALIDATION)
  v1::SubmitFeedbackRequest request;
  if (!request.ParseFromString(text)) return;
  v1::SubmitFeedbackRequest canonical;
  if (ValidateFeedback(request, SmallVocabulary(), &canonical).ok()) {
    (void)WithNewConcepts(SmallVocabulary(), canonical);
  }
#else
#error "TAACO_FUZZ_<target> must be defined"
#endif
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzOne(data, size);
  return 0;
}
