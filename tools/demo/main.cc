// taaco-demo: drives the three running services the way their users do: an
// operator imports a persona's first 39 tasks as feedback, a caregiver app
// submits the 40th, the model retrains by itself, and a robot asks about
// the remaining tasks in complete world states. Prints every answer with
// its explanation, and the accuracy. Each role calls with its own token
// (--operator_token_file, --caregiver_token_file, --robot_token_file; any
// not given falls back to --token/--token_file).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "common/api/proto_conversion.h"
#include "common/client/channel_security.h"
#include "common/client/tool_client_flags.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

ABSL_FLAG(std::string, scoring_addr, "127.0.0.1:50051", "concept-scoring");
ABSL_FLAG(std::string, personalization_addr, "127.0.0.1:50052",
          "personalization");
ABSL_FLAG(std::string, feedback_addr, "127.0.0.1:50053", "feedback-ingest");
ABSL_FLAG(std::string, data_dir, "",
          "TAACo dataset (default: $TAACO_DATA_DIR or ../shared/taaco-data)");
ABSL_FLAG(std::string, persona, "personaA", "Persona to import");
ABSL_FLAG(int, train_tasks, 40,
          "Tasks imported as feedback; the rest are predicted");
ABSL_FLAG(int, show, 12, "Predictions printed in full");
ABSL_FLAG(int, wait_seconds, 180, "How long to wait for the model");
ABSL_FLAG(std::string, operator_token_file, "",
          "Token for the score lookup and the import (role operator)");
ABSL_FLAG(std::string, caregiver_token_file, "",
          "Token for the piece of feedback (role caregiver, for the user)");
ABSL_FLAG(std::string, robot_token_file, "",
          "Token for the predictions (role robot, for the user)");

namespace {

using namespace taaco;  // NOLINT: a demo reads better without prefixes

// A channel to `address` as the role whose token is in `token_file` (the
// tool's --token/--token_file if empty); exits on a bad flag.
std::shared_ptr<grpc::Channel> Connect(const std::string& address,
                                       const std::string& token_file) {
  ChannelSecurityOptions options = ToolClientSecurityFromFlags();
  if (!token_file.empty()) {
    options.token.clear();
    options.token_file = token_file;
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      MakeServiceChannel(address, options);
  if (!channel.ok()) {
    std::fprintf(stderr, "demo: %s\n", channel.status().ToString().c_str());
    std::exit(2);
  }
  return *std::move(channel);
}

bool WaitHealthy(const std::string& label, const std::string& address,
                 const std::string& service) {
  // Health needs no token; the operator's channel is as good as any.
  auto stub = grpc::health::v1::Health::NewStub(
      Connect(address, absl::GetFlag(FLAGS_operator_token_file)));
  grpc::Status status;
  for (int attempt = 0; attempt < 50; ++attempt) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::seconds(2));
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    status = stub->Check(&context, request, &response);
    if (status.ok() &&
        response.status() == grpc::health::v1::HealthCheckResponse::SERVING) {
      std::printf("  %-16s %-18s SERVING\n", label.c_str(), address.c_str());
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::printf("  %-16s %-18s %s\n", label.c_str(), address.c_str(),
              status.error_message().c_str());
  return false;
}

// The core library's name of an adaptation ("do_now"), "?" if unset.
std::string AdaptationText(v1::Adaptation adaptation) {
  absl::StatusOr<Adaptation> core = AdaptationFromProto(adaptation);
  return core.ok() ? std::string(AdaptationName(*core)) : "?";
}

int Fail(const std::string& what, const grpc::Status& status) {
  std::fprintf(stderr, "demo: %s failed: %s\n", what.c_str(),
               status.error_message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  const std::string persona = absl::GetFlag(FLAGS_persona);
  const int train_tasks = absl::GetFlag(FLAGS_train_tasks);
  const std::string user = "demo-" + persona;
  if (train_tasks < 2) {
    std::fprintf(stderr, "demo: --train_tasks must be at least 2\n");
    return 2;
  }

  std::printf("== health (grpc.health.v1)\n");
  if (!WaitHealthy("concept-scoring", absl::GetFlag(FLAGS_scoring_addr),
                   "taaco.v1.ConceptScoring") ||
      !WaitHealthy("feedback-ingest", absl::GetFlag(FLAGS_feedback_addr),
                   "taaco.v1.FeedbackIngest") ||
      !WaitHealthy("personalization", absl::GetFlag(FLAGS_personalization_addr),
                   "taaco.v1.Personalization")) {
    return 1;
  }
  const std::string operator_token = absl::GetFlag(FLAGS_operator_token_file);
  auto scoring = v1::ConceptScoring::NewStub(
      Connect(absl::GetFlag(FLAGS_scoring_addr), operator_token));
  auto feedback_as_operator = v1::FeedbackIngest::NewStub(
      Connect(absl::GetFlag(FLAGS_feedback_addr), operator_token));
  auto feedback_as_caregiver = v1::FeedbackIngest::NewStub(
      Connect(absl::GetFlag(FLAGS_feedback_addr),
              absl::GetFlag(FLAGS_caregiver_token_file)));
  auto personalization = v1::Personalization::NewStub(
      Connect(absl::GetFlag(FLAGS_personalization_addr),
              absl::GetFlag(FLAGS_robot_token_file)));

  std::printf("\n== concept-scoring: two pairs\n");
  {
    v1::ScoreRequest request;
    for (const auto& [component, concept_text] :
         std::vector<std::pair<std::string, std::string>>{
             {"coffee", "is a perishable item"},
             {"ceramic mug", "is a fragile object"}}) {
      v1::ScoreQuery* query = request.add_queries();
      query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
      query->set_component(component);
      query->set_concept_text(concept_text);
    }
    grpc::ClientContext context;
    v1::ScoreResponse response;
    if (grpc::Status s = scoring->Score(&context, request, &response);
        !s.ok()) {
      return Fail("Score", s);
    }
    for (const v1::ScoreResult& result : response.results()) {
      std::printf(
          "  (%s, \"%s\") = %.3f  [%s, %s%s]\n",
          result.query().component().c_str(),
          result.query().concept_text().c_str(), result.score(),
          v1::ScoreSource_Name(result.source()).c_str(),
          result.scorer().c_str(),
          result.neighbours_size() > 0
              ? absl::StrCat(", nearest: ", result.neighbours(0).component())
                    .c_str()
              : "");
    }
  }

  const std::string data_dir = ResolveDataDir(absl::GetFlag(FLAGS_data_dir));
  const std::string persona_dir = absl::StrCat(data_dir, "/personas/", persona);
  absl::StatusOr<std::string> preferences =
      ReadFileToString(persona_dir + "/preferences.jsonl");
  absl::StatusOr<std::string> concepts =
      ReadFileToString(persona_dir + "/all_concepts.json");
  if (!preferences.ok() || !concepts.ok()) {
    std::fprintf(stderr, "demo: cannot read %s\n", persona_dir.c_str());
    return 1;
  }

  absl::StatusOr<std::vector<TaskFeedback>> tasks =
      ParsePreferencesJsonl(*preferences);
  absl::StatusOr<Vocabulary> vocabulary = ParseVocabularyJson(*concepts);
  if (!tasks.ok() || !vocabulary.ok() ||
      tasks->size() < static_cast<size_t>(train_tasks)) {
    std::fprintf(stderr, "demo: %s has fewer than %d tasks\n",
                 persona_dir.c_str(), train_tasks);
    return 1;
  }

  std::printf(
      "\n== feedback-ingest: ImportPersona(%s, first %d tasks) as user %s "
      "(operator)\n",
      persona.c_str(), train_tasks - 1, user.c_str());
  const absl::Time import_start = absl::Now();
  {
    v1::ImportPersonaRequest request;
    request.set_user_id(user);
    request.set_preferences_jsonl(*preferences);
    request.set_all_concepts_json(*concepts);
    request.set_max_tasks(train_tasks - 1);
    grpc::ClientContext context;
    v1::ImportPersonaResponse response;
    if (grpc::Status s =
            feedback_as_operator->ImportPersona(&context, request, &response);
        !s.ok()) {
      return Fail("ImportPersona", s);
    }
    std::printf("  %d feedback records stored (%d new)\n",
                response.feedback_ids_size(), response.imported());
  }
  std::printf("\n== feedback-ingest: SubmitFeedback(task %d) (caregiver)\n",
              train_tasks);
  {
    v1::SubmitFeedbackRequest request;
    request.set_user_id(user);
    // The same id on every run: a retry or a second run stores nothing new.
    request.set_client_request_id(
        absl::StrCat("demo-", persona, "-task-", train_tasks));
    TaskFeedbackToProto((*tasks)[train_tasks - 1], request.mutable_task(),
                        request.mutable_preferences());
    grpc::ClientContext context;
    v1::SubmitFeedbackResponse response;
    if (grpc::Status s =
            feedback_as_caregiver->SubmitFeedback(&context, request, &response);
        !s.ok()) {
      return Fail("SubmitFeedback", s);
    }
    std::printf(
        "  stored as %s%s; retraining is triggered by "
        "feedback-ingest\n",
        response.feedback_id().c_str(),
        response.duplicate() ? " (already there)" : "");
  }

  std::printf("\n== personalization: waiting for the model (robot)\n");
  v1::ModelInfo info;
  const absl::Time deadline =
      absl::Now() + absl::Seconds(absl::GetFlag(FLAGS_wait_seconds));
  while (true) {
    grpc::ClientContext context;
    v1::GetModelInfoRequest request;
    request.set_user_id(user);
    const grpc::Status s =
        personalization->GetModelInfo(&context, request, &info);
    if (s.ok() && info.model_version() > 0 &&
        info.feedback_count() == train_tasks && !info.training_in_progress()) {
      break;
    }
    if (absl::Now() > deadline) {
      std::fprintf(stderr, "demo: no model after %d s\n",
                   absl::GetFlag(FLAGS_wait_seconds));
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::printf(
      "  model version %lld from %d feedback records, train loss %.3f, %.1f s "
      "after the import\n",
      static_cast<long long>(info.model_version()), info.feedback_count(),
      info.train_loss(), absl::ToDoubleSeconds(absl::Now() - import_start));

  // The held-out tasks, each in complete world states (one per preference
  // level, irrelevant facts drawn at random), as a robot would see them.
  const std::vector<TaskFeedback> held_out(
      tasks->begin() + std::min<size_t>(train_tasks, tasks->size()),
      tasks->end());
  absl::StatusOr<std::vector<Datapoint>> datapoints = ExpandForTesting(
      held_out, *vocabulary, DefaultStateConflicts(), /*seed=*/7);
  if (!datapoints.ok()) return 1;

  v1::PredictBatchRequest batch;
  batch.set_user_id(user);
  batch.set_num_explanations(2);
  for (const Datapoint& datapoint : *datapoints) {
    v1::PredictItem* item = batch.add_items();
    *item->mutable_task() = TaskToProto(datapoint.task);
    for (size_t s = 0; s < datapoint.state.size(); ++s) {
      v1::StateVariable* variable = item->mutable_state()->add_variables();
      variable->set_name(vocabulary->state_variables[s]);
      variable->set_value(datapoint.state[s] == StateValue::kTrue);
    }
  }
  std::printf(
      "\n== personalization: PredictBatch over the %zu held-out tasks (%d "
      "situations)\n",
      held_out.size(), batch.items_size());
  v1::PredictBatchResponse predictions;
  {
    grpc::ClientContext context;
    if (grpc::Status s =
            personalization->PredictBatch(&context, batch, &predictions);
        !s.ok()) {
      return Fail("PredictBatch", s);
    }
  }
  int correct = 0;
  int explained = 0;
  int with_explanation = 0;
  for (int i = 0; i < predictions.responses_size(); ++i) {
    const Datapoint& datapoint = (*datapoints)[i];
    const v1::PredictResponse& answer = predictions.responses(i);
    const bool right =
        answer.adaptation() == AdaptationToProto(datapoint.label);
    correct += right ? 1 : 0;
    if (datapoint.HasExplanation() && answer.explanations_size() > 0) {
      ++with_explanation;
      const v1::Explanation& top = answer.explanations(0);
      bool hit = false;
      if (top.has_concept_ref()) {
        for (const ConceptPair& pair : datapoint.explanations) {
          hit |= pair.item == top.concept_ref().component() &&
                 pair.concept_text == top.concept_ref().concept_text();
        }
      } else if (datapoint.trigger_state >= 0) {
        hit = vocabulary->state_variables[datapoint.trigger_state] ==
              top.state_variable();
      }
      explained += hit ? 1 : 0;
    }
    if (i < absl::GetFlag(FLAGS_show)) {
      std::vector<std::string> true_facts;
      for (size_t s = 0; s < datapoint.state.size(); ++s) {
        if (datapoint.state[s] == StateValue::kTrue) {
          true_facts.push_back(vocabulary->state_variables[s]);
        }
      }
      std::printf("\n  task: %s (%s)\n  state: %s\n",
                  datapoint.task.action.c_str(),
                  datapoint.task.activity.c_str(),
                  true_facts.empty() ? "(nothing notable)"
                                     : absl::StrJoin(true_facts, ", ").c_str());
      std::printf(
          "  robot: %-9s p=%.2f   person wants: %-9s %s\n",
          AdaptationText(answer.adaptation()).c_str(),
          answer.probabilities(static_cast<int>(answer.adaptation()) - 1)
              .probability(),
          AdaptationText(AdaptationToProto(datapoint.label)).c_str(),
          right ? "ok" : "WRONG");
      for (const v1::Explanation& explanation : answer.explanations()) {
        std::printf("    because %s  (p=%.2f)\n",
                    explanation.sentence().c_str(), explanation.probability());
      }
    }
  }
  std::printf("\n== result\n  prediction accuracy %.3f (%d of %d situations)\n",
              static_cast<double>(correct) / predictions.responses_size(),
              correct, predictions.responses_size());
  if (with_explanation > 0) {
    std::printf("  explanation accuracy %.3f (%d of %d explained situations)\n",
                static_cast<double>(explained) / with_explanation, explained,
                with_explanation);
  }
  std::printf("  model version %lld; estimated scores used: %s\n",
              static_cast<long long>(predictions.responses(0).model_version()),
              predictions.responses(0).used_estimated_scores() ? "yes" : "no");
  return 0;
}
