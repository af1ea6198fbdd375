#include "services/personalization/personalization_service.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/core/model/question_ranking.h"
#include "common/metrics/metrics_registry.h"
#include "common/server/size_limited_unary_handler.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"

namespace taaco {
namespace {

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(message);
}

absl::Status CheckUserId(const std::string& user_id) {
  return ValidateId(user_id, "user_id");
}

// The tokens one prediction of `task` needs under `vocabulary`;
// INVALID_ARGUMENT naming `field` if that is over the limit.
absl::StatusOr<int64_t> CheckTaskTokens(const v1::Task& task,
                                        const Vocabulary& vocabulary,
                                        absl::string_view field) {
  const int64_t tokens = PredictionTokens(task, vocabulary);
  if (tokens > limits::kTokensPerPredict) {
    return Invalid(absl::StrCat(
        field, ": ", tokens, " tokens under this user's vocabulary, at most ",
        limits::kTokensPerPredict, " (fewer objects or locations)"));
  }
  return tokens;
}

// Times a training and counts it by what it did.
absl::StatusOr<TrainingOutcome> Measured(
    const char* model,
    const std::function<absl::StatusOr<TrainingOutcome>()>& train,
    bool settle = false) {
  const absl::Time start = absl::Now();
  absl::StatusOr<TrainingOutcome> outcome = train();
  const char* result = !outcome.ok()                         ? "failed"
                       : !outcome->model_version.has_value() ? "removed"
                       : outcome->unchanged                  ? "unchanged"
                       : outcome->warm_started               ? "warm"
                       : settle                              ? "settled"
                                                             : "full";
  metrics::Counter("taaco_trainings_total",
                   "Trainings by model (user, prior) and result (full, warm, "
                   "settled, unchanged, removed, failed)",
                   {{"model", model}, {"result", result}})
      .Increment();
  if (outcome.ok() && !outcome->unchanged) {
    metrics::Histogram("taaco_training_seconds",
                       "Wall time of trainings that trained, by model",
                       metrics::TrainingBuckets(), {{"model", model}})
        .Observe(absl::ToDoubleSeconds(absl::Now() - start));
  }
  return outcome;
}

prometheus::Histogram& PredictLatency() {
  static prometheus::Histogram& histogram = metrics::Histogram(
      "taaco_predict_latency_seconds",
      "Predict calls answered, from arrival to answer (scores fetched, "
      "model run)",
      metrics::LatencyBuckets());
  return histogram;
}

}  // namespace

PersonalizationService::PersonalizationService(
    PersonalizationOptions options, ModelStore* store,
    v1::ConceptScoring::StubInterface* scoring,
    v1::FeedbackIngest::StubInterface* feedback)
    : WithRequestSizeLimits(v1::Personalization::service_full_name()),
      options_(std::move(options)),
      store_(store),
      feedback_(feedback),
      predict_scores_(scoring, options_.scoring_deadline),
      registry_(store, options_.max_resident_models, options_.on_corrupt_model),
      feedback_source_(feedback),
      training_score_source_(scoring, options_.training_scoring_deadline),
      prior_({.config = options_.model_config,
              .max_feedback = options_.prior_max_feedback,
              .check_contributors = options_.prior_check_contributors,
              .tolerance = options_.training.promotion_tolerance},
             &feedback_source_, &training_score_source_, store,
             &install_mutex_),
      user_training_(
          [&] {
            UserModelTraining::Options training = options_.training;
            training.config = options_.model_config;
            return training;
          }(),
          &feedback_source_, &training_score_source_, store, &registry_,
          &prior_, &install_mutex_),
      training_(
          [this](const std::string& user,
                 const std::function<bool()>& still_wanted, bool settle) {
            absl::StatusOr<TrainingOutcome> outcome = Measured(
                "user",
                [&] {
                  return user_training_.Train(user, still_wanted, settle);
                },
                settle);
            if (outcome.ok()) NotePromotion(user, *outcome);
            return outcome;
          },
          {.threads = options_.training_threads,
           .settle_after = options_.settle_after}),
      prior_training_(
          [this](const std::string&, const std::function<bool()>&, bool) {
            absl::StatusOr<TrainingOutcome> outcome =
                Measured("prior", [this] { return prior_.Train(); });
            if (outcome.ok()) {
              NotePromotion(std::string(ModelStore::kPriorOwner), *outcome);
            }
            return outcome;
          },
          {.threads = 1}),
      cold_predicts_(options_.cold_predict_threads) {
  MarkMethodCallback(
      MethodIndex(service_full_name(), "Predict"),
      new SizeLimitedUnaryHandler<v1::PredictRequest, v1::PredictResponse>(
          "Predict", limits::kPredictRequestBytes,
          [this](grpc::CallbackServerContext* context,
                 const v1::PredictRequest* request,
                 v1::PredictResponse* response) {
            return Predict(context, request, response);
          }));
  using Self = PersonalizationService;
  // PredictBatch's and SuggestQuestions' legal requests take up to the
  // port's limit.
  constexpr size_t kSmall = limits::kSmallRequestBytes;
  LimitRequestBytes("Train", kSmall, &Self::Train);
  LimitRequestBytes("GetModelInfo", kSmall, &Self::GetModelInfo);
  LimitRequestBytes("DeleteModel", kSmall, &Self::DeleteModel);
  LimitRequestBytes("RollbackModel", kSmall, &Self::RollbackModel);
  LimitRequestBytes("UnpinModel", kSmall, &Self::UnpinModel);
  LimitRequestBytes("TrainPrior", kSmall, &Self::TrainPrior);
  LimitRequestBytes("ListDecisions", kSmall, &Self::ListDecisions);
  LimitRequestBytes("GetDecision", kSmall, &Self::GetDecision);
  LimitRequestBytes("DeleteDecisions", kSmall, &Self::DeleteDecisions);
  LimitRequestBytes("ListAuditEvents", kSmall, &Self::ListAuditEvents);
  if (absl::Status loaded = prior_.LoadStored(); !loaded.ok()) {
    // Users without a model get FAILED_PRECONDITION until the next prior.
    Log(LogLevel::kError, "prior_not_loaded",
        {{"error", std::string(loaded.message())}});
  }
  if (options_.prior_retrain_interval > absl::ZeroDuration()) {
    // At most once per interval, and only of changed feedback
    // (PopulationPrior::Train keeps the prior when nothing changed). Not at
    // start-up: the stored prior answers meanwhile, and feedback-ingest may
    // not be up yet.
    prior_schedule_ =
        std::make_unique<PeriodicTask>(options_.prior_retrain_interval, [this] {
          prior_training_.Schedule(std::string(ModelStore::kPriorOwner));
        });
  }
  scrape_metrics_.push_back(metrics::ScrapeTimeMetrics::Get()->Add(
      "taaco_resident_models", "Users' models in memory",
      prometheus::MetricType::Gauge, {},
      [this] { return static_cast<double>(registry_.resident()); }));
  scrape_metrics_.push_back(metrics::ScrapeTimeMetrics::Get()->Add(
      "taaco_prior_version",
      "Version of the population prior serving (0: none)",
      prometheus::MetricType::Gauge, {}, [this] {
        std::shared_ptr<const ServingModel> prior = prior_.serving();
        return prior == nullptr ? 0.0
                                : static_cast<double>(prior->meta.version);
      }));
}

absl::StatusOr<PersonalizationService::ModelChoice>
PersonalizationService::ModelFor(const std::string& user_id) {
  absl::StatusOr<std::shared_ptr<const ServingModel>> model =
      registry_.Get(user_id);
  if (model.ok()) return ModelChoice{*std::move(model), v1::MODEL_SOURCE_USER};
  if (model.status().code() != absl::StatusCode::kNotFound) {
    return model.status();
  }
  if (std::shared_ptr<const ServingModel> prior = prior_.serving()) {
    return ModelChoice{std::move(prior), v1::MODEL_SOURCE_PRIOR};
  }
  return absl::FailedPreconditionError(absl::StrCat(
      "user ", user_id,
      " has no trained model yet and there is no population prior: submit "
      "feedback to feedback-ingest; a model is trained from it automatically",
      training_.InProgress(user_id) ? " (training is in progress now)" : ""));
}

absl::Status PersonalizationService::ParseState(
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
  return absl::OkStatus();
}

// A Predict between preparing and answering: all it needs, also on a pool
// thread.
struct PersonalizationService::PendingPredict {
  std::shared_ptr<const ServingModel> serving;
  v1::ModelSource source = v1::MODEL_SOURCE_USER;
  Task task;
  std::vector<StateValue> state;
  ScoreFetcher::TaskScores scores;
  int num_explanations = 1;
  double confidence_floor = 0;
};

absl::Status PersonalizationService::PreparePredict(
    const ModelChoice& choice, const v1::Task& task_proto,
    const v1::WorldState& state_proto, int num_explanations,
    double confidence_floor, const std::string& prefix,
    PendingPredict& predict) {
  predict.serving = choice.serving;
  predict.source = choice.source;
  RETURN_IF_ERROR(
      ParseState(*predict.serving, state_proto, prefix, predict.state));
  predict.task = TaskFromProto(task_proto);
  predict.num_explanations = std::max(1, num_explanations);
  predict.confidence_floor = confidence_floor;
  predict.scores =
      predict_scores_.LookUpTask(predict.task, predict.serving->concept_keys);
  return absl::OkStatus();
}

absl::Status PersonalizationService::Answer(const PendingPredict& predict,
                                            v1::PredictResponse* response) {
  const ServingModel& serving = *predict.serving;
  absl::StatusOr<Prediction> prediction = serving.model->Predict(
      predict.task, predict.state, predict.scores.scores.in_order,
      predict.num_explanations, predict.scores.scores.uncertainty);
  if (!prediction.ok()) return prediction.status();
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
    return absl::InternalError(
        "the model produced no valid probabilities for this task");
  }

  const Adaptation chosen = ConservativeAdaptation(prediction->probabilities,
                                                   predict.confidence_floor);
  response->set_adaptation(AdaptationToProto(chosen));
  response->set_conservative(chosen != prediction->adaptation);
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
  response->set_model_source(predict.source);
  response->set_used_estimated_scores(predict.scores.scores.any_estimated);
  response->set_estimated_share(prediction->estimated_share);
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* PersonalizationService::Predict(
    grpc::CallbackServerContext* context, const v1::PredictRequest* request,
    v1::PredictResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time start = absl::Now();
  auth::Principal caller;
  if (absl::Status s = AuthorizeCall(*context, auth::methods::kPredict,
                                     request->user_id(), &caller);
      !s.ok()) {
    reactor->Finish(ToGrpcStatus(s));
    return reactor;
  }
  PendingPredict pending;  // moved to the heap only if it must wait
  if (absl::Status s = StartPredict(*request, pending); !s.ok()) {
    reactor->Finish(ToGrpcStatus(s));
    return reactor;
  }
  if (pending.scores.complete()) {
    const absl::Status answered = Answer(pending, response);
    if (answered.ok()) {
      RecordDecision(request->user_id(), caller.subject, request->task(),
                     request->state(), response);
      PredictLatency().Observe(absl::ToDoubleSeconds(absl::Now() - start));
    }
    reactor->Finish(ToGrpcStatus(answered));
    return reactor;
  }
  // Fetching may mean an LLM call that takes seconds: not on gRPC's few
  // callback threads, which every warm Predict needs.
  cold_predicts_.Schedule([this, context, request, reactor, response, start,
                           subject = std::move(caller.subject),
                           cold = std::make_shared<PendingPredict>(
                               std::move(pending))] {
    // A robot that gave up while this waited in the queue (its deadline
    // passed) gets no LLM calls made on its behalf.
    if (context->IsCancelled()) {
      reactor->Finish(grpc::Status(grpc::StatusCode::CANCELLED,
                                   "cancelled before its scores were fetched"));
      return;
    }
    absl::Status status =
        predict_scores_.FetchRest(cold->scores, options_.predict_cache_only);
    if (status.ok()) status = Answer(*cold, response);
    if (status.ok()) {
      RecordDecision(request->user_id(), subject, request->task(),
                     request->state(), response);
      PredictLatency().Observe(absl::ToDoubleSeconds(absl::Now() - start));
    }
    reactor->Finish(ToGrpcStatus(status));
  });
  return reactor;
}

absl::Status PersonalizationService::StartPredict(
    const v1::PredictRequest& request, PendingPredict& predict) {
  RETURN_IF_ERROR(CheckUserId(request.user_id()));
  RETURN_IF_ERROR(ValidateTask(request.task(), "task"));
  RETURN_IF_ERROR(ValidateWorldState(request.state(), ""));
  RETURN_IF_ERROR(
      ValidateNumExplanations(request.num_explanations(), "num_explanations"));
  RETURN_IF_ERROR(
      ValidateConfidenceFloor(request.confidence_floor(), "confidence_floor"));
  ASSIGN_OR_RETURN(const ModelChoice choice, ModelFor(request.user_id()));
  RETURN_IF_ERROR(CheckTaskTokens(request.task(),
                                  choice.serving->model->vocabulary(), "task")
                      .status());
  return PreparePredict(choice, request.task(), request.state(),
                        request.num_explanations(), request.confidence_floor(),
                        "", predict);
}

grpc::Status PersonalizationService::PredictBatch(
    grpc::ServerContext* context, const v1::PredictBatchRequest* request,
    v1::PredictBatchResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    auth::Principal caller;
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kPredictBatch,
                                  request->user_id(), &caller));
    RETURN_IF_ERROR(CheckUserId(request->user_id()));
    if (request->items_size() == 0) return Invalid("items: must not be empty");
    if (request->items_size() > limits::kBatchItems) {
      return Invalid(absl::StrCat("items: at most ", limits::kBatchItems,
                                  ", got ", request->items_size()));
    }
    RETURN_IF_ERROR(ValidateNumExplanations(request->num_explanations(),
                                            "num_explanations"));
    RETURN_IF_ERROR(ValidateConfidenceFloor(request->confidence_floor(),
                                            "confidence_floor"));
    for (int i = 0; i < request->items_size(); ++i) {
      const std::string prefix = absl::StrCat("items[", i, "].");
      RETURN_IF_ERROR(ValidateTask(request->items(i).task(), prefix + "task"));
      RETURN_IF_ERROR(ValidateWorldState(request->items(i).state(), prefix));
    }
    ASSIGN_OR_RETURN(const ModelChoice choice, ModelFor(request->user_id()));
    int64_t tokens = 0;
    for (int i = 0; i < request->items_size(); ++i) {
      ASSIGN_OR_RETURN(const int64_t item_tokens,
                       CheckTaskTokens(request->items(i).task(),
                                       choice.serving->model->vocabulary(),
                                       absl::StrCat("items[", i, "].task")));
      tokens += item_tokens;
    }
    if (tokens > limits::kTokensPerBatch) {
      return Invalid(absl::StrCat("items: ", tokens, " tokens in all, at most ",
                                  limits::kTokensPerBatch,
                                  " (split the batch)"));
    }
    // Every item first, so that what their scores miss is fetched in one call.
    std::vector<PendingPredict> items(request->items_size());
    std::vector<ScoreFetcher::TaskScores*> partials;
    partials.reserve(items.size());
    for (int i = 0; i < request->items_size(); ++i) {
      RETURN_IF_ERROR(PreparePredict(
          choice, request->items(i).task(), request->items(i).state(),
          request->num_explanations(), request->confidence_floor(),
          absl::StrCat("items[", i, "]."), items[i]));
      partials.push_back(&items[i].scores);
    }
    // A caller that gave up is owed no LLM calls and no more arithmetic.
    if (context->IsCancelled()) {
      return absl::CancelledError("the caller cancelled");
    }
    RETURN_IF_ERROR(
        predict_scores_.FetchRest(partials, options_.predict_cache_only));
    for (const PendingPredict& item : items) {
      if (context->IsCancelled()) {
        response->Clear();
        return absl::CancelledError("the caller cancelled");
      }
      if (absl::Status s = Answer(item, response->add_responses()); !s.ok()) {
        response->Clear();
        return s;
      }
    }
    // Only once every item answered: a failed batch records nothing.
    for (int i = 0; i < request->items_size(); ++i) {
      RecordDecision(request->user_id(), caller.subject,
                     request->items(i).task(), request->items(i).state(),
                     response->mutable_responses(i));
    }
    return absl::OkStatus();
  }());
}

grpc::Status PersonalizationService::SuggestQuestions(
    grpc::ServerContext* context, const v1::SuggestQuestionsRequest* request,
    v1::SuggestQuestionsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kSuggestQuestions,
                                  request->user_id()));
    RETURN_IF_ERROR(CheckUserId(request->user_id()));
    const int candidates = request->candidates_size();
    if (candidates == 0) return Invalid("candidates: must not be empty");
    if (candidates > limits::kBatchItems) {
      return Invalid(absl::StrCat("candidates: at most ", limits::kBatchItems,
                                  ", got ", candidates));
    }
    if (request->k() < 0 || request->k() > limits::kQuestions) {
      return Invalid(absl::StrCat("k: must be 0-", limits::kQuestions, ", got ",
                                  request->k()));
    }
    for (int i = 0; i < candidates; ++i) {
      RETURN_IF_ERROR(ValidateTask(request->candidates(i),
                                   absl::StrCat("candidates[", i, "]")));
    }
    ASSIGN_OR_RETURN(const ModelChoice choice, ModelFor(request->user_id()));
    const ServingModel& serving = *choice.serving;
    const std::vector<std::string>& variables =
        serving.model->vocabulary().state_variables;
    // Each candidate as usual and with each state variable true alone.
    const int situations = 1 + static_cast<int>(variables.size());
    if (int64_t{candidates} * situations > limits::kQuestionPredictions) {
      return Invalid(absl::StrCat(
          "candidates: ", candidates, " tasks in ", situations,
          " situations each (as usual and each of this user's state "
          "variables true) are ",
          int64_t{candidates} * situations, " predictions, at most ",
          limits::kQuestionPredictions));
    }
    std::vector<PendingPredict> items(candidates);
    std::vector<ScoreFetcher::TaskScores*> partials;
    for (int i = 0; i < candidates; ++i) {
      const std::string field = absl::StrCat("candidates[", i, "]");
      RETURN_IF_ERROR(CheckTaskTokens(request->candidates(i),
                                      serving.model->vocabulary(), field)
                          .status());
      // Every situation is made below; the state given here is empty.
      RETURN_IF_ERROR(PreparePredict(choice, request->candidates(i),
                                     v1::WorldState(), 1, 0, field + ".",
                                     items[i]));
      partials.push_back(&items[i].scores);
    }
    if (context->IsCancelled()) {
      return absl::CancelledError("the caller cancelled");
    }
    RETURN_IF_ERROR(
        predict_scores_.FetchRest(partials, options_.predict_cache_only));
    std::vector<SituationAnswer> answers;
    answers.reserve(static_cast<size_t>(candidates) * situations);
    for (int i = 0; i < candidates; ++i) {
      RETURN_IF_ERROR(AnswerSituations(
          i, static_cast<int>(variables.size()),
          [&](const std::vector<StateValue>& state)
              -> absl::StatusOr<std::array<double, kNumAdaptations>> {
            ASSIGN_OR_RETURN(
                const Prediction prediction,
                serving.model->Predict(items[i].task, state,
                                       items[i].scores.scores.in_order, 1,
                                       items[i].scores.scores.uncertainty));
            for (double p : prediction.probabilities) {
              if (!std::isfinite(p)) {
                return absl::InternalError(
                    "the model produced no valid probabilities for a "
                    "candidate");
              }
            }
            return prediction.probabilities;
          },
          answers));
    }
    for (const RankedQuestion& ranked :
         RankQuestions(answers, request->k() == 0 ? 3 : request->k())) {
      v1::Question* question = response->add_questions();
      question->set_candidate(ranked.candidate);
      *question->mutable_task() = request->candidates(ranked.candidate);
      for (int v = 0; v < static_cast<int>(variables.size()); ++v) {
        v1::StateVariable* variable =
            question->mutable_state()->add_variables();
        variable->set_name(variables[v]);
        variable->set_value(v == ranked.true_variable);
      }
      for (const auto& [adaptation, probability] :
           {std::pair{ranked.first, ranked.first_probability},
            std::pair{ranked.second, ranked.second_probability}}) {
        v1::AdaptationProbability* unsure = question->add_unsure_between();
        unsure->set_adaptation(AdaptationToProto(adaptation));
        unsure->set_probability(probability);
      }
      question->set_uncertainty(ranked.uncertainty);
      question->set_reason(QuestionReason(ranked, variables));
    }
    response->set_model_version(serving.meta.version);
    response->set_model_source(choice.source);
    return absl::OkStatus();
  }());
}

}  // namespace taaco
