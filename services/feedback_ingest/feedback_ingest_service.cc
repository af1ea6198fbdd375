#include "services/feedback_ingest/feedback_ingest_service.h"

#include <chrono>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/core/domain/dataset_loader.h"
#include "common/metrics/metrics_registry.h"
#include "common/server/audit_listing.h"
#include "common/util/fnv_hash.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"
#include "google/protobuf/util/time_util.h"
#include "services/feedback_ingest/feedback_validation.h"

namespace taaco {
absl::StatusOr<FeedbackStore::WriteResult>
FeedbackIngestService::WriteAndScheduleRetrain(FeedbackStore::WriteJob job) {
  const std::string user_id = job.user_id;
  absl::StatusOr<FeedbackStore::WriteResult> result =
      store_->Write(std::move(job));
  if (!result.ok()) return result;
  if (result->retrain_generation > 0) {
    scheduler_->Notify(user_id, result->retrain_generation);
  }
  static prometheus::Counter& acknowledged = metrics::Counter(
      "taaco_feedback_acknowledged_total",
      "Feedback records committed and acknowledged (repeats of a "
      "client_request_id not counted)");
  static prometheus::Counter& repeated = metrics::Counter(
      "taaco_feedback_duplicates_total",
      "Submissions acknowledged as repeats of a client_request_id");
  for (const FeedbackStore::SubmitResult& stored : result->submissions) {
    (stored.duplicate ? repeated : acknowledged).Increment();
  }
  return result;
}

FeedbackIngestService::FeedbackIngestService(
    FeedbackStore* store, RetrainScheduler* scheduler,
    v1::Personalization::StubInterface* personalization)
    : WithRequestSizeLimits(v1::FeedbackIngest::service_full_name()),
      store_(store),
      scheduler_(scheduler),
      personalization_(personalization),
      outbox_metric_(metrics::ScrapeTimeMetrics::Get()->Add(
          "taaco_outbox_pending",
          "Users whose retrain is queued in the outbox and not yet done",
          prometheus::MetricType::Gauge, {}, [store] {
            absl::StatusOr<int64_t> count = store->CountPendingRetrains();
            return count.ok() ? static_cast<double>(*count) : -1.0;
          })) {
  using Self = FeedbackIngestService;
  // ImportPersona's legal requests take up to the port's limit.
  LimitRequestBytes("SubmitFeedback", limits::kFeedbackRequestBytes,
                    &Self::SubmitFeedback);
  LimitRequestBytes("CorrectDecision", limits::kFeedbackRequestBytes,
                    &Self::CorrectDecision);
  LimitRequestBytes("ListCorrections", limits::kListCorrectionsRequestBytes,
                    &Self::ListCorrections);
  constexpr size_t kSmall = limits::kSmallRequestBytes;
  LimitRequestBytes("ListFeedback", kSmall, &Self::ListFeedback);
  LimitRequestBytes("GetFeedback", kSmall, &Self::GetFeedback);
  LimitRequestBytes("DeleteFeedback", kSmall, &Self::DeleteFeedback);
  LimitRequestBytes("DeleteUser", kSmall, &Self::DeleteUser);
  LimitRequestBytes("AddConcept", kSmall, &Self::AddConcept);
  LimitRequestBytes("GetVocabulary", kSmall, &Self::GetVocabulary);
  LimitRequestBytes("SetPriorConsent", kSmall, &Self::SetPriorConsent);
  LimitRequestBytes("GetPriorConsent", kSmall, &Self::GetPriorConsent);
  LimitRequestBytes("ListPriorContributors", kSmall,
                    &Self::ListPriorContributors);
  LimitRequestBytes("ListAuditEvents", kSmall, &Self::ListAuditEvents);
}

grpc::Status FeedbackIngestService::SubmitFeedback(
    grpc::ServerContext* context, const v1::SubmitFeedbackRequest* request,
    v1::SubmitFeedbackResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kSubmitFeedback,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(
        ValidateId(request->client_request_id(), "client_request_id"));
    // The writer checks the rest against the vocabulary it commits with.
    FeedbackStore::WriteJob job;
    job.user_id = request->user_id();
    job.submissions.push_back(*request);
    ASSIGN_OR_RETURN(const FeedbackStore::WriteResult result,
                     WriteAndScheduleRetrain(std::move(job)));
    response->set_feedback_id(result.submissions.front().feedback_id);
    response->set_duplicate(result.submissions.front().duplicate);
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::ListFeedback(
    grpc::ServerContext* context, const v1::ListFeedbackRequest* request,
    v1::ListFeedbackResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kListFeedback,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    int page_size = request->page_size() == 0 ? 100 : request->page_size();
    if (page_size < 1 || page_size > limits::kFeedbackPageSize) {
      return absl::InvalidArgumentError(
          absl::StrCat("page_size: must be 0-", limits::kFeedbackPageSize));
    }
    int64_t after = 0;
    if (!request->page_token().empty() &&
        (!absl::SimpleAtoi(request->page_token(), &after) || after < 0)) {
      return absl::InvalidArgumentError(
          "page_token: not a token from a previous response");
    }
    absl::StatusOr<std::vector<v1::Feedback>> page =
        store_->List(request->user_id(), after, page_size + 1);
    if (!page.ok()) return page.status();
    bool more = static_cast<int>(page->size()) > page_size;
    if (more) page->resize(page_size);
    // A page never outgrows what callers' channels accept: it ends early,
    // with a token, once its records reach limits::kFeedbackPageBytes.
    size_t bytes = 0;
    for (size_t i = 0; i < page->size(); ++i) {
      bytes += (*page)[i].ByteSizeLong();
      if (i > 0 && bytes > limits::kFeedbackPageBytes) {
        page->resize(i);
        more = true;
        break;
      }
    }
    for (v1::Feedback& record : *page)
      *response->add_feedback() = std::move(record);
    if (more) {
      response->set_next_page_token(std::to_string(
          response->feedback(response->feedback_size() - 1).sequence()));
    }
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::GetFeedback(
    grpc::ServerContext* context, const v1::GetFeedbackRequest* request,
    v1::Feedback* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetFeedback,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(ValidateId(request->feedback_id(), "feedback_id"));
    ASSIGN_OR_RETURN(*response,
                     store_->Get(request->user_id(), request->feedback_id()));
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::DeleteFeedback(
    grpc::ServerContext* context, const v1::DeleteFeedbackRequest* request,
    v1::DeleteFeedbackResponse* /*response*/) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kDeleteFeedback,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(ValidateId(request->feedback_id(), "feedback_id"));
    ASSIGN_OR_RETURN(
        const int64_t generation,
        store_->Delete(request->user_id(), request->feedback_id()));
    scheduler_->Notify(request->user_id(), generation);
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::DeleteUser(
    grpc::ServerContext* context, const v1::DeleteUserRequest* request,
    v1::DeleteUserResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kDeleteUser,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    absl::StatusOr<FeedbackStore::DeletedUser> deleted =
        store_->DeleteUser(request->user_id());
    if (!deleted.ok()) return deleted.status();
    response->set_feedback_deleted(deleted->feedback_deleted);
    // Delete the model now if personalization is reachable; otherwise the
    // queued retrain (of a user with no feedback) removes it later, and the
    // outbox keeps the user's id until it has.
    if (personalization_ != nullptr) {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() +
                           std::chrono::seconds(2));
      v1::DeleteModelRequest delete_request;
      delete_request.set_user_id(request->user_id());
      v1::DeleteModelResponse delete_response;
      const grpc::Status status = personalization_->DeleteModel(
          &context, delete_request, &delete_response);
      response->set_model_deleted(status.ok() &&
                                  delete_response.versions_deleted() > 0);
      // The robot's recorded decisions go too. Without personalization
      // they cannot: the caller is told, and a repeat of DeleteUser (which
      // finds no feedback left) finishes the deletion.
      grpc::ClientContext decisions_context;
      decisions_context.set_deadline(std::chrono::system_clock::now() +
                                     std::chrono::seconds(10));
      v1::DeleteDecisionsRequest decisions_request;
      decisions_request.set_user_id(request->user_id());
      v1::DeleteDecisionsResponse decisions_response;
      const grpc::Status decisions = personalization_->DeleteDecisions(
          &decisions_context, decisions_request, &decisions_response);
      if (!decisions.ok()) {
        scheduler_->Notify(request->user_id(), deleted->retrain_generation);
        return absl::UnavailableError(absl::StrCat(
            "the user's feedback is deleted, but personalization did not "
            "delete their recorded decisions (",
            decisions.error_message(), "): call DeleteUser again"));
      }
      response->set_decisions_deleted(decisions_response.decisions_deleted());
      if (status.ok()) {
        // Nothing is left to retrain, so nothing may keep the user's id.
        RETURN_IF_ERROR(store_->FinishUserDeletion(
            request->user_id(), deleted->retrain_generation));
        return absl::OkStatus();
      }
    }
    scheduler_->Notify(request->user_id(), deleted->retrain_generation);
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::AddConcept(
    grpc::ServerContext* context, const v1::AddConceptRequest* request,
    v1::Vocabulary* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kAddConcept,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    if (!ComponentTypeFromProto(request->definition().component_type()).ok()) {
      return absl::InvalidArgumentError(
          "definition.component_type: unknown component type");
    }
    const std::string& text = request->definition().concept_text();
    RETURN_IF_ERROR(ValidateText(text, "definition.concept_text"));
    FeedbackStore::WriteJob job;
    job.user_id = request->user_id();
    job.add_concepts.push_back(request->definition());
    job.add_concepts.back().set_concept_text(
        std::string(absl::StripAsciiWhitespace(text)));
    ASSIGN_OR_RETURN(const FeedbackStore::WriteResult result,
                     WriteAndScheduleRetrain(std::move(job)));
    *response = VocabularyToProto(result.vocabulary);
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::GetVocabulary(
    grpc::ServerContext* context, const v1::GetVocabularyRequest* request,
    v1::Vocabulary* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetVocabulary,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    ASSIGN_OR_RETURN(const Vocabulary vocabulary,
                     store_->GetVocabulary(request->user_id()));
    *response = VocabularyToProto(vocabulary);
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::ImportPersona(
    grpc::ServerContext* context, const v1::ImportPersonaRequest* request,
    v1::ImportPersonaResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kImportPersona,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    if (request->max_tasks() < 0 || request->skip_tasks() < 0) {
      return absl::InvalidArgumentError(request->max_tasks() < 0
                                            ? "max_tasks: must be >= 0"
                                            : "skip_tasks: must be >= 0");
    }
    absl::StatusOr<std::vector<TaskFeedback>> tasks =
        ParsePreferencesJsonl(request->preferences_jsonl());
    if (!tasks.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("preferences_jsonl: ", tasks.status().message()));
    }
    if (tasks->empty()) {
      return absl::InvalidArgumentError("preferences_jsonl: no tasks");
    }
    if (tasks->size() > static_cast<size_t>(limits::kImportPersonaTasks)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "preferences_jsonl: at most ", limits::kImportPersonaTasks,
          " tasks, got ", tasks->size()));
    }
    std::optional<Vocabulary> replacement;
    if (!request->all_concepts_json().empty()) {
      absl::StatusOr<Vocabulary> parsed =
          ParseVocabularyJson(request->all_concepts_json());
      if (!parsed.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat("all_concepts_json: ", parsed.status().message()));
      }
      RETURN_IF_ERROR(ValidateVocabulary(*parsed, "all_concepts_json"));
      replacement = *std::move(parsed);
    }
    ASSIGN_OR_RETURN(const Vocabulary current,
                     store_->GetVocabulary(request->user_id()));
    const Vocabulary& vocabulary =
        replacement.has_value() ? *replacement : current;

    const size_t begin = std::min<size_t>(request->skip_tasks(), tasks->size());
    const size_t end =
        request->max_tasks() == 0
            ? tasks->size()
            : std::min(tasks->size(), begin + request->max_tasks());
    // Request ids derived from the file and position: importing again stores
    // nothing new.
    const uint64_t file_hash = Fnv1a64(request->preferences_jsonl());
    FeedbackStore::WriteJob job;
    job.user_id = request->user_id();
    job.replace_vocabulary = replacement;
    if (request->has_contribute_to_prior()) {
      job.prior_consent = request->contribute_to_prior();
    }
    for (size_t i = begin; i < end; ++i) {
      v1::SubmitFeedbackRequest submission;
      submission.set_user_id(request->user_id());
      submission.set_client_request_id(
          absl::StrFormat("import-%016x-%d", file_hash, i));
      TaskFeedbackToProto((*tasks)[i], submission.mutable_task(),
                          submission.mutable_preferences());
      v1::SubmitFeedbackRequest canonical;
      if (absl::Status s = ValidateFeedback(submission, vocabulary, &canonical);
          !s.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat("preferences_jsonl: task ", i + 1, ": ", s.message()));
      }
      job.submissions.push_back(std::move(canonical));
    }
    ASSIGN_OR_RETURN(const FeedbackStore::WriteResult result,
                     WriteAndScheduleRetrain(std::move(job)));
    for (const FeedbackStore::SubmitResult& stored : result.submissions) {
      if (!stored.duplicate) response->set_imported(response->imported() + 1);
      response->add_feedback_ids(stored.feedback_id);
    }
    Log(LogLevel::kInfo, "persona_imported",
        {{"user", LoggedUserId(request->user_id())},
         {"tasks", std::to_string(result.submissions.size())},
         {"new", std::to_string(response->imported())}});
    return absl::OkStatus();
  }());
}

absl::Status FeedbackIngestService::ReadPriorConsent(
    const std::string& user_id, v1::PriorConsent* response) {
  ASSIGN_OR_RETURN(const FeedbackStore::PriorConsent consent,
                   store_->GetPriorConsent(user_id));
  response->set_user_id(user_id);
  response->set_contribute(consent.contribute);
  if (consent.updated_unix_ms > 0) {
    *response->mutable_updated_at() =
        google::protobuf::util::TimeUtil::MillisecondsToTimestamp(
            consent.updated_unix_ms);
  }
  return absl::OkStatus();
}

grpc::Status FeedbackIngestService::SetPriorConsent(
    grpc::ServerContext* context, const v1::SetPriorConsentRequest* request,
    v1::PriorConsent* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kSetPriorConsent,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    // Through the writer like feedback: committed before the answer. The
    // prior is retrained on its own schedule, the user's model not at all.
    FeedbackStore::WriteJob job;
    job.user_id = request->user_id();
    job.prior_consent = request->contribute();
    RETURN_IF_ERROR(store_->Write(std::move(job)).status());
    Log(LogLevel::kInfo, "prior_consent_set",
        {{"user", LoggedUserId(request->user_id())},
         {"contribute", request->contribute() ? "true" : "false"}});
    return ReadPriorConsent(request->user_id(), response);
  }());
}

grpc::Status FeedbackIngestService::GetPriorConsent(
    grpc::ServerContext* context, const v1::GetPriorConsentRequest* request,
    v1::PriorConsent* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetPriorConsent,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    return ReadPriorConsent(request->user_id(), response);
  }());
}

grpc::Status FeedbackIngestService::ListPriorContributors(
    grpc::ServerContext* context,
    const v1::ListPriorContributorsRequest* request,
    v1::ListPriorContributorsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(
        AuthorizeCall(*context, auth::methods::kListPriorContributors, ""));
    const int page_size = request->page_size() == 0
                              ? limits::kContributorPageSize
                              : request->page_size();
    if (page_size < 1 || page_size > limits::kContributorPageSize) {
      return absl::InvalidArgumentError(
          absl::StrCat("page_size: must be 0-", limits::kContributorPageSize));
    }
    // The token is the last user id of the previous page.
    if (!request->page_token().empty()) {
      RETURN_IF_ERROR(ValidateId(request->page_token(), "page_token"));
    }
    ASSIGN_OR_RETURN(
        std::vector<std::string> page,
        store_->ListPriorContributors(request->page_token(), page_size + 1));
    const bool more = static_cast<int>(page.size()) > page_size;
    if (more) page.resize(page_size);
    if (more) response->set_next_page_token(page.back());
    for (std::string& user_id : page) {
      response->add_user_ids(std::move(user_id));
    }
    return absl::OkStatus();
  }());
}

namespace {

// A correction is validated as the one-level feedback it becomes; its
// errors name the correction's own fields.
absl::Status AsCorrectionError(const absl::Status& status) {
  constexpr absl::string_view kLevel = "preferences[0].";
  if (status.code() != absl::StatusCode::kInvalidArgument ||
      !absl::StartsWith(status.message(), kLevel)) {
    return status;
  }
  return absl::InvalidArgumentError(status.message().substr(kLevel.size()));
}

}  // namespace

grpc::Status FeedbackIngestService::CorrectDecision(
    grpc::ServerContext* context, const v1::CorrectDecisionRequest* request,
    v1::SubmitFeedbackResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kCorrectDecision,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(ValidateId(request->decision_id(), "decision_id"));
    RETURN_IF_ERROR(
        ValidateId(request->client_request_id(), "client_request_id"));
    if (!AdaptationFromProto(request->adaptation()).ok()) {
      return InvalidField("adaptation", "must be one of the four adaptations");
    }
    if (request->conditions_size() > limits::kConditionsPerLevel) {
      return InvalidField(
          "conditions", absl::StrCat("at most ", limits::kConditionsPerLevel));
    }
    if (request->explanations_size() > limits::kExplanationsPerLevel) {
      return InvalidField(
          "explanations",
          absl::StrCat("at most ", limits::kExplanationsPerLevel));
    }
    if (request->new_concepts_size() > limits::kNewConceptsPerRequest) {
      return InvalidField(
          "new_concepts",
          absl::StrCat("at most ", limits::kNewConceptsPerRequest));
    }
    for (int i = 0; i < request->conditions_size(); ++i) {
      RETURN_IF_ERROR(ValidateText(request->conditions(i),
                                   absl::StrCat("conditions[", i, "]")));
    }
    if (personalization_ == nullptr) {
      return absl::FailedPreconditionError(
          "this feedback-ingest reaches no personalization service to read "
          "the decision from");
    }
    // The decision, read with this service's identity: the caller was
    // checked for the user above, and the decision must be that user's.
    grpc::ClientContext get_context;
    get_context.set_deadline(std::chrono::system_clock::now() +
                             std::chrono::seconds(10));
    v1::GetDecisionRequest get;
    get.set_user_id(request->user_id());
    get.set_decision_id(request->decision_id());
    get.set_without_corrections(true);  // this service holds them
    v1::Decision decision;
    if (const grpc::Status got =
            personalization_->GetDecision(&get_context, get, &decision);
        !got.ok()) {
      if (got.error_code() == grpc::StatusCode::NOT_FOUND) {
        return absl::NotFoundError(
            "decision_id: no such decision of this user (decisions are kept "
            "for personalization's --decision_retention)");
      }
      return absl::UnavailableError(
          absl::StrCat("personalization did not return the decision: ",
                       got.error_message()));
    }
    // A fact given as the reason must have held when the robot decided.
    for (int i = 0; i < request->conditions_size(); ++i) {
      const std::string condition(
          absl::StripAsciiWhitespace(request->conditions(i)));
      bool held = false;
      for (const v1::StateVariable& variable : decision.state().variables()) {
        held = held || (variable.name() == condition && variable.value());
      }
      if (!held) {
        return InvalidField(
            absl::StrCat("conditions[", i, "]"),
            absl::StrCat("\"", condition,
                         "\" was not true in the decision's world state"));
      }
    }
    v1::SubmitFeedbackRequest submission;
    submission.set_user_id(request->user_id());
    submission.set_client_request_id(request->client_request_id());
    *submission.mutable_task() = decision.task();
    v1::Preference* level = submission.add_preferences();
    level->set_adaptation(request->adaptation());
    *level->mutable_conditions() = request->conditions();
    *level->mutable_explanations() = request->explanations();
    *submission.mutable_new_concepts() = request->new_concepts();
    // Checked here for errors that name the correction's fields; the
    // writer checks again against the vocabulary it commits with.
    ASSIGN_OR_RETURN(const Vocabulary vocabulary,
                     store_->GetVocabulary(request->user_id()));
    v1::SubmitFeedbackRequest canonical;
    RETURN_IF_ERROR(AsCorrectionError(
        ValidateFeedback(submission, vocabulary, &canonical)));
    FeedbackStore::WriteJob job;
    job.user_id = request->user_id();
    job.decision_id = request->decision_id();
    job.submissions.push_back(std::move(submission));
    absl::StatusOr<FeedbackStore::WriteResult> result =
        WriteAndScheduleRetrain(std::move(job));
    if (!result.ok()) return AsCorrectionError(result.status());
    response->set_feedback_id(result->submissions.front().feedback_id);
    response->set_duplicate(result->submissions.front().duplicate);
    Log(LogLevel::kInfo, "decision_corrected",
        {{"user", LoggedUserId(request->user_id())},
         {"duplicate", response->duplicate() ? "true" : "false"}});
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::ListCorrections(
    grpc::ServerContext* context, const v1::ListCorrectionsRequest* request,
    v1::ListCorrectionsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kListCorrections,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    if (request->decision_ids_size() == 0 ||
        request->decision_ids_size() > limits::kCorrectionQueries) {
      return InvalidField(
          "decision_ids",
          absl::StrCat("1-", limits::kCorrectionQueries, " ids"));
    }
    std::vector<std::string> ids;
    for (int i = 0; i < request->decision_ids_size(); ++i) {
      RETURN_IF_ERROR(ValidateId(request->decision_ids(i),
                                 absl::StrCat("decision_ids[", i, "]")));
      ids.push_back(request->decision_ids(i));
    }
    ASSIGN_OR_RETURN(std::vector<v1::Correction> corrections,
                     store_->ListCorrections(request->user_id(), ids));
    for (v1::Correction& correction : corrections) {
      *response->add_corrections() = std::move(correction);
    }
    return absl::OkStatus();
  }());
}

grpc::Status FeedbackIngestService::ListAuditEvents(
    grpc::ServerContext* context, const v1::ListAuditEventsRequest* request,
    v1::ListAuditEventsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(
        AuthorizeCall(*context, auth::methods::kListFeedbackAuditEvents, ""));
    return taaco::ListAuditEvents(audit_log_, *request, response);
  }());
}

}  // namespace taaco
