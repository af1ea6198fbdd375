#include "services/personalization/personalization_service.h"

#include <chrono>
#include <cmath>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/core/concept_score_table.h"
#include "common/core/datapoint_expansion.h"
#include "common/util/structured_log.h"
#include "common/util/text_normalization.h"
#include "services/personalization/remote_embedder.h"

namespace taaco {
namespace {

grpc::Status Invalid(const std::string& message) {
  return {grpc::StatusCode::INVALID_ARGUMENT, message};
}

grpc::Status CheckUserId(const std::string& user_id) {
  return ToGrpcStatus(ValidateId(user_id, "user_id"));
}

std::chrono::system_clock::time_point DeadlineIn(absl::Duration duration) {
  return std::chrono::system_clock::now() +
         absl::ToChronoMilliseconds(duration);
}

absl::Status FromGrpc(const grpc::Status& status, absl::string_view what) {
  if (status.ok()) return absl::OkStatus();
  // Any transport-level failure of a dependency is "try again later".
  const bool down = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                    status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
  const absl::Status converted = FromGrpcStatus(status);
  return absl::Status(down ? absl::StatusCode::kUnavailable : converted.code(),
                      absl::StrCat(what, ": ", converted.message()));
}

}  // namespace

PersonalizationService::PersonalizationService(
    PersonalizationOptions options, ModelStore* store,
    v1::ConceptScoring::StubInterface* scoring,
    v1::FeedbackIngest::StubInterface* feedback)
    : options_(std::move(options)),
      store_(store),
      scoring_(scoring),
      feedback_(feedback),
      predict_scores_(scoring, options_.scoring_deadline),
      training_scores_(scoring, options_.training_scoring_deadline),
      registry_(store, options_.max_resident_models, options_.on_corrupt_model),
      training_(
          [this](const std::string& user,
                 const std::function<bool()>& still_wanted) {
            return TrainUser(user, still_wanted);
          },
          {.threads = options_.training_threads}),
      cold_predicts_(options_.cold_predict_threads) {}

absl::StatusOr<v1::TrainResponse> PersonalizationService::TrainUser(
    const std::string& user_id, const std::function<bool()>& still_wanted) {
  const absl::Time start = absl::Now();
  v1::Vocabulary vocabulary_proto;
  {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(absl::Seconds(10)));
    v1::GetVocabularyRequest request;
    request.set_user_id(user_id);
    if (absl::Status s = FromGrpc(
            feedback_->GetVocabulary(&context, request, &vocabulary_proto),
            "feedback-ingest GetVocabulary");
        !s.ok()) {
      return s;
    }
  }
  std::vector<TaskFeedback> tasks;
  std::string page_token;
  do {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(absl::Seconds(30)));
    v1::ListFeedbackRequest request;
    request.set_user_id(user_id);
    request.set_page_size(1000);
    request.set_page_token(page_token);
    v1::ListFeedbackResponse page;
    if (absl::Status s =
            FromGrpc(feedback_->ListFeedback(&context, request, &page),
                     "feedback-ingest ListFeedback");
        !s.ok()) {
      return s;
    }
    for (const v1::Feedback& record : page.feedback()) {
      absl::StatusOr<TaskFeedback> task =
          TaskFeedbackFromProto(record.task(), record.preferences());
      if (!task.ok()) return task.status();
      tasks.push_back(*std::move(task));
    }
    page_token = page.next_page_token();
  } while (!page_token.empty());

  v1::TrainResponse response;
  response.set_feedback_count(static_cast<int>(tasks.size()));
  if (tasks.empty()) {
    // No feedback (withdrawn or deleted): no model may remain.
    absl::MutexLock lock(&install_mutex_);
    absl::StatusOr<int> deleted = store_->DeleteAll(user_id);
    if (!deleted.ok()) return deleted.status();
    registry_.Remove(user_id);
    Log(LogLevel::kInfo, "model_removed", {{"user_id", user_id}});
    return response;
  }
  const Vocabulary vocabulary = VocabularyFromProto(vocabulary_proto);
  absl::StatusOr<std::vector<Datapoint>> datapoints =
      ExpandForTraining(tasks, vocabulary);
  if (!datapoints.ok()) return datapoints.status();

  absl::StatusOr<std::unique_ptr<RemoteEmbedder>> embedder =
      RemoteEmbedder::Connect(scoring_, absl::Seconds(30));
  if (!embedder.ok()) return embedder.status();
  absl::StatusOr<std::unique_ptr<TaacoModel>> model =
      TaacoModel::Create(options_.model_config, vocabulary, **embedder);
  if (!model.ok()) return model.status();

  std::vector<ConceptPair> pairs;
  absl::flat_hash_set<std::string> seen;
  for (const TaskFeedback& task : tasks) {
    for (ConceptPair& pair : (*model)->RequiredScores(task.task)) {
      if (seen.insert(ConceptScoreTable::Key(pair.type, pair.item,
                                             pair.concept_text))
              .second) {
        pairs.push_back(std::move(pair));
      }
    }
  }
  absl::StatusOr<ScoreFetcher::Scores> scores =
      training_scores_.Fetch(pairs, /*cache_only=*/false);
  if (!scores.ok()) return scores.status();

  absl::StatusOr<TrainingReport> report =
      (*model)->Train(*datapoints, scores->Table(pairs));
  if (!report.ok()) return report.status();

  ModelRecord record;
  absl::StatusOr<std::string> blob = (*model)->Serialize();
  if (!blob.ok()) return blob.status();
  record.blob = *std::move(blob);
  // From here on the model only answers Predict.
  (*model)->ReleaseTrainingState();
  record.meta.feedback_count = static_cast<int>(tasks.size());
  record.meta.datapoints = report->datapoints;
  record.meta.train_loss = report->final_loss;
  record.meta.train_accuracy = report->train_accuracy;
  record.meta.trained_unix_ms = absl::ToUnixMillis(absl::Now());
  record.meta.config = options_.model_config.ToString();
  absl::StatusOr<int64_t> version;
  {
    absl::MutexLock lock(&install_mutex_);
    if (!still_wanted()) {
      Log(LogLevel::kInfo, "training_discarded", {{"user_id", user_id}});
      return absl::AbortedError(absl::StrCat(
          "the model of user ", user_id, " was deleted during its training"));
    }
    version = store_->Put(user_id, record);
    if (!version.ok()) return version.status();
    record.meta.version = *version;
    registry_.Install(user_id, std::make_shared<ServingModel>(*std::move(model),
                                                              record.meta));
  }

  const double millis = absl::ToDoubleMilliseconds(absl::Now() - start);
  response.set_model_version(*version);
  response.set_train_loss(report->final_loss);
  response.set_train_accuracy(report->train_accuracy);
  response.set_datapoints(report->datapoints);
  response.set_duration_ms(millis);
  Log(LogLevel::kInfo, "model_trained",
      {{"user_id", user_id},
       {"version", std::to_string(*version)},
       {"feedback", std::to_string(tasks.size())},
       {"datapoints", std::to_string(report->datapoints)},
       {"train_accuracy", std::to_string(report->train_accuracy)},
       {"ms", std::to_string(static_cast<int64_t>(millis))}});
  return response;
}

absl::StatusOr<std::shared_ptr<const ServingModel>>
PersonalizationService::ModelFor(const std::string& user_id) {
  absl::StatusOr<std::shared_ptr<const ServingModel>> model =
      registry_.Get(user_id);
  if (model.ok() || model.status().code() != absl::StatusCode::kNotFound)
    return model;
  return absl::FailedPreconditionError(absl::StrCat(
      "user ", user_id,
      " has no trained model yet: submit feedback to feedback-ingest; a model "
      "is "
      "trained from it automatically",
      training_.InProgress(user_id) ? " (training is in progress now)" : ""));
}

grpc::Status PersonalizationService::ParseState(
    const ServingModel& serving, const v1::WorldState& state_proto,
    const std::string& prefix, std::vector<StateValue>& state) {
  const Vocabulary& vocabulary = serving.model->vocabulary();
  state.assign(vocabulary.state_variables.size(), StateValue::kUnknown);
  std::vector<bool> given(state.size(), false);
  for (int i = 0; i < state_proto.variables_size(); ++i) {
    const v1::StateVariable& variable = state_proto.variables(i);
    const int index = serving.state_index.Find(variable.name());
    auto field = [&] {
      return absl::StrCat(prefix, "state.variables[", i, "].name");
    };
    if (index < 0) {
      return Invalid(
          absl::StrCat(field(), ": \"", variable.name(),
                       "\" is not one of this user's state variables (",
                       absl::StrJoin(vocabulary.state_variables, ", "), ")"));
    }
    if (given[index]) return Invalid(absl::StrCat(field(), ": listed twice"));
    given[index] = true;
    state[index] = variable.value() ? StateValue::kTrue : StateValue::kFalse;
  }
  return grpc::Status::OK;
}

// A Predict between preparing and answering: all it needs, also on a pool
// thread.
struct PersonalizationService::PendingPredict {
  std::shared_ptr<const ServingModel> serving;
  Task task;
  std::vector<StateValue> state;
  ScoreFetcher::TaskScores scores;
  int num_explanations = 1;
};

grpc::Status PersonalizationService::PreparePredict(
    std::shared_ptr<const ServingModel> serving, const v1::Task& task_proto,
    const v1::WorldState& state_proto, int num_explanations,
    const std::string& prefix, PendingPredict& predict) {
  predict.serving = std::move(serving);
  if (grpc::Status s =
          ParseState(*predict.serving, state_proto, prefix, predict.state);
      !s.ok()) {
    return s;
  }
  predict.task = TaskFromProto(task_proto);
  predict.num_explanations = std::max(1, num_explanations);
  predict.scores =
      predict_scores_.LookUpTask(predict.task, predict.serving->concept_keys);
  return grpc::Status::OK;
}

grpc::Status PersonalizationService::Answer(const PendingPredict& predict,
                                            v1::PredictResponse* response) {
  const ServingModel& serving = *predict.serving;
  absl::StatusOr<Prediction> prediction = serving.model->Predict(
      predict.task, predict.state, predict.scores.scores.in_order,
      predict.num_explanations);
  if (!prediction.ok()) return ToGrpcStatus(prediction.status());
  // A robot must never act on a NaN read as DO_NOW.
  bool finite = true;
  for (double p : prediction->probabilities)
    finite = finite && std::isfinite(p);
  for (const ExplanationItem& item : prediction->explanations) {
    finite = finite && std::isfinite(item.probability);
  }
  if (!finite) {
    Log(LogLevel::kError, "non_finite_prediction",
        {{"model_version", std::to_string(serving.meta.version)}});
    return {grpc::StatusCode::INTERNAL,
            "the model produced no valid probabilities for this task"};
  }

  response->set_adaptation(AdaptationToProto(prediction->adaptation));
  for (int c = 0; c < kNumAdaptations; ++c) {
    v1::AdaptationProbability* probability = response->add_probabilities();
    probability->set_adaptation(AdaptationToProto(static_cast<Adaptation>(c)));
    probability->set_probability(prediction->probabilities[c]);
  }
  for (const ExplanationItem& item : prediction->explanations) {
    v1::Explanation* explanation = response->add_explanations();
    if (item.is_state) {
      explanation->set_state_variable(item.state_variable);
    } else {
      *explanation->mutable_concept_ref() = ConceptPairToProto(item.pair);
    }
    explanation->set_probability(item.probability);
    explanation->set_sentence(item.sentence);
  }
  response->set_model_version(serving.meta.version);
  response->set_used_estimated_scores(predict.scores.scores.any_estimated);
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* PersonalizationService::Predict(
    grpc::CallbackServerContext* context, const v1::PredictRequest* request,
    v1::PredictResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  if (absl::Status s =
          AuthorizeCall(*context, auth::methods::kPredict, request->user_id());
      !s.ok()) {
    reactor->Finish(ToGrpcStatus(s));
    return reactor;
  }
  PendingPredict pending;  // moved to the heap only if it must wait
  if (grpc::Status s = StartPredict(*request, pending); !s.ok()) {
    reactor->Finish(s);
    return reactor;
  }
  if (pending.scores.complete()) {
    reactor->Finish(Answer(pending, response));
    return reactor;
  }
  // Fetching may mean an LLM call that takes seconds: not on gRPC's few
  // callback threads, which every warm Predict needs.
  cold_predicts_.Schedule([this, context, reactor, response,
                           cold = std::make_shared<PendingPredict>(
                               std::move(pending))] {
    // A robot that gave up while this waited in the queue (its deadline
    // passed) gets no LLM calls made on its behalf.
    if (context->IsCancelled()) {
      reactor->Finish(grpc::Status(grpc::StatusCode::CANCELLED,
                                   "cancelled before its scores were fetched"));
      return;
    }
    grpc::Status status = ToGrpcStatus(
        predict_scores_.FetchRest(cold->scores, options_.predict_cache_only));
    if (status.ok()) status = Answer(*cold, response);
    reactor->Finish(status);
  });
  return reactor;
}

grpc::Status PersonalizationService::StartPredict(
    const v1::PredictRequest& request, PendingPredict& predict) {
  if (grpc::Status s = CheckUserId(request.user_id()); !s.ok()) return s;
  if (absl::Status s = ValidateTask(request.task(), ""); !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (absl::Status s = ValidateWorldState(request.state(), ""); !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (absl::Status s = ValidateNumExplanations(request.num_explanations(),
                                               "num_explanations");
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      ModelFor(request.user_id());
  if (!serving.ok()) return ToGrpcStatus(serving.status());
  if (const int64_t tokens =
          PredictionTokens(request.task(), (*serving)->model->vocabulary());
      tokens > limits::kTokensPerPredict) {
    return Invalid(absl::StrCat(
        "task: ", tokens, " tokens under this user's vocabulary, at most ",
        limits::kTokensPerPredict, " (fewer objects or locations)"));
  }
  return PreparePredict(*std::move(serving), request.task(), request.state(),
                        request.num_explanations(), "", predict);
}

grpc::Status PersonalizationService::PredictBatch(
    grpc::ServerContext* context, const v1::PredictBatchRequest* request,
    v1::PredictBatchResponse* response) {
  if (absl::Status s = AuthorizeCall(*context, auth::methods::kPredictBatch,
                                     request->user_id());
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (grpc::Status s = CheckUserId(request->user_id()); !s.ok()) return s;
  if (request->items_size() == 0) return Invalid("items: must not be empty");
  if (request->items_size() > limits::kBatchItems) {
    return Invalid(absl::StrCat("items: at most ", limits::kBatchItems,
                                ", got ", request->items_size()));
  }
  if (absl::Status s = ValidateNumExplanations(request->num_explanations(),
                                               "num_explanations");
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  for (int i = 0; i < request->items_size(); ++i) {
    const std::string prefix = absl::StrCat("items[", i, "].");
    if (absl::Status s = ValidateTask(request->items(i).task(), prefix);
        !s.ok()) {
      return ToGrpcStatus(s);
    }
    if (absl::Status s = ValidateWorldState(request->items(i).state(), prefix);
        !s.ok()) {
      return ToGrpcStatus(s);
    }
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      ModelFor(request->user_id());
  if (!serving.ok()) return ToGrpcStatus(serving.status());
  int64_t tokens = 0;
  for (int i = 0; i < request->items_size(); ++i) {
    const int64_t item_tokens = PredictionTokens(
        request->items(i).task(), (*serving)->model->vocabulary());
    if (item_tokens > limits::kTokensPerPredict) {
      return Invalid(absl::StrCat(
          "items[", i, "].task: ", item_tokens,
          " tokens under this user's vocabulary, at most ",
          limits::kTokensPerPredict, " (fewer objects or locations)"));
    }
    tokens += item_tokens;
  }
  if (tokens > limits::kTokensPerBatch) {
    return Invalid(absl::StrCat("items: ", tokens, " tokens in all, at most ",
                                limits::kTokensPerBatch, " (split the batch)"));
  }
  // Every item first, so that what their scores miss is fetched in one call.
  std::vector<PendingPredict> items(request->items_size());
  std::vector<ScoreFetcher::TaskScores*> partials;
  partials.reserve(items.size());
  for (int i = 0; i < request->items_size(); ++i) {
    if (grpc::Status s = PreparePredict(
            *serving, request->items(i).task(), request->items(i).state(),
            request->num_explanations(), absl::StrCat("items[", i, "]."),
            items[i]);
        !s.ok()) {
      return s;
    }
    partials.push_back(&items[i].scores);
  }
  // A caller that gave up is owed no LLM calls and no more arithmetic.
  if (context->IsCancelled()) {
    return {grpc::StatusCode::CANCELLED, "the caller cancelled"};
  }
  if (grpc::Status s = ToGrpcStatus(
          predict_scores_.FetchRest(partials, options_.predict_cache_only));
      !s.ok()) {
    return s;
  }
  for (const PendingPredict& item : items) {
    if (context->IsCancelled()) {
      response->Clear();
      return {grpc::StatusCode::CANCELLED, "the caller cancelled"};
    }
    if (grpc::Status s = Answer(item, response->add_responses()); !s.ok()) {
      response->Clear();
      return s;
    }
  }
  return grpc::Status::OK;
}

grpc::Status PersonalizationService::Train(grpc::ServerContext* context,
                                           const v1::TrainRequest* request,
                                           v1::TrainResponse* response) {
  if (absl::Status s =
          AuthorizeCall(*context, auth::methods::kTrain, request->user_id());
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (grpc::Status s = CheckUserId(request->user_id()); !s.ok()) return s;
  std::shared_ptr<TrainingQueue::Waiter> waiter =
      training_.Schedule(request->user_id());
  if (request->wait()) {
    absl::StatusOr<v1::TrainResponse> result = waiter->Wait();
    if (!result.ok()) return ToGrpcStatus(result.status());
    *response = *std::move(result);
    return grpc::Status::OK;
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      registry_.Get(request->user_id());
  if (serving.ok()) {
    response->set_model_version((*serving)->meta.version);
    response->set_feedback_count((*serving)->meta.feedback_count);
    response->set_datapoints((*serving)->meta.datapoints);
  }
  return grpc::Status::OK;
}

grpc::Status PersonalizationService::GetModelInfo(
    grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
    v1::ModelInfo* response) {
  if (absl::Status s = AuthorizeCall(*context, auth::methods::kGetModelInfo,
                                     request->user_id());
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (grpc::Status s = CheckUserId(request->user_id()); !s.ok()) return s;
  response->set_user_id(request->user_id());
  response->set_training_in_progress(training_.InProgress(request->user_id()));
  if (std::optional<TrainingQueue::Failure> failure =
          training_.LastFailure(request->user_id())) {
    response->set_last_training_error(failure->error);
    const int64_t millis = absl::ToUnixMillis(failure->when);
    response->mutable_last_training_error_time()->set_seconds(millis / 1000);
    response->mutable_last_training_error_time()->set_nanos(
        static_cast<int>((millis % 1000) * 1000000));
    response->set_failed_training_attempts(failure->attempts);
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      registry_.Get(request->user_id());
  if (!serving.ok()) {
    if (serving.status().code() == absl::StatusCode::kNotFound)
      return grpc::Status::OK;
    return ToGrpcStatus(serving.status());
  }
  const ModelMeta& meta = (*serving)->meta;
  response->set_model_version(meta.version);
  response->set_feedback_count(meta.feedback_count);
  *response->mutable_vocabulary() =
      VocabularyToProto((*serving)->model->vocabulary());
  response->mutable_last_trained()->set_seconds(meta.trained_unix_ms / 1000);
  response->mutable_last_trained()->set_nanos(
      static_cast<int>((meta.trained_unix_ms % 1000) * 1000000));
  response->set_train_loss(meta.train_loss);
  response->set_config(meta.config);
  response->set_serving_older_version(meta.older_than_stored);
  return grpc::Status::OK;
}

grpc::Status PersonalizationService::DeleteModel(
    grpc::ServerContext* context, const v1::DeleteModelRequest* request,
    v1::DeleteModelResponse* response) {
  if (absl::Status s = AuthorizeCall(*context, auth::methods::kDeleteModel,
                                     request->user_id());
      !s.ok()) {
    return ToGrpcStatus(s);
  }
  if (grpc::Status s = CheckUserId(request->user_id()); !s.ok()) return s;
  absl::MutexLock lock(&install_mutex_);
  training_.NoteDeletion(request->user_id());
  absl::StatusOr<int> deleted = store_->DeleteAll(request->user_id());
  if (!deleted.ok()) return ToGrpcStatus(deleted.status());
  registry_.Remove(request->user_id());
  response->set_versions_deleted(*deleted);
  return grpc::Status::OK;
}

}  // namespace taaco
