// Personalization's model management: training on request, what a user's
// model is, rolling it back and pinning it, deleting it, and the record of
// its promotions.
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/metrics/metrics_registry.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"
#include "google/protobuf/util/time_util.h"
#include "services/personalization/personalization_service.h"

namespace taaco {
namespace {

void SetTimestamp(int64_t unix_ms, google::protobuf::Timestamp* timestamp) {
  *timestamp =
      google::protobuf::util::TimeUtil::MillisecondsToTimestamp(unix_ms);
}

void FillVersion(const ModelMeta& meta, v1::ModelVersion* proto) {
  proto->set_version(meta.version);
  SetTimestamp(meta.trained_unix_ms, proto->mutable_trained());
  proto->set_feedback_count(meta.feedback_count);
  proto->set_promoted(meta.promoted);
  proto->set_rejection_reason(meta.rejection_reason);
  *proto->mutable_replay() = ReplayFiguresToProto(meta.replay);
  proto->set_baseline(meta.baseline);
  if (!meta.baseline.empty()) {
    *proto->mutable_baseline_replay() =
        ReplayFiguresToProto(meta.baseline_replay);
  }
  proto->set_new_prohibited_errors(meta.new_prohibited);
}

void FillTrainResponse(const TrainingOutcome& outcome,
                       v1::TrainResponse* response) {
  response->set_feedback_count(outcome.feedback_count);
  response->set_contributors(outcome.contributors);
  if (outcome.model_version.has_value()) {
    response->set_model_version(*outcome.model_version);
    response->set_train_loss(outcome.report.final_loss);
    response->set_train_accuracy(outcome.report.train_accuracy);
    response->set_datapoints(outcome.report.datapoints);
    response->set_duration_ms(outcome.duration_ms);
    response->set_warm_started(outcome.warm_started);
    response->set_from_prior(outcome.from_prior);
    response->set_rejected(!outcome.meta.promoted);
    response->set_rejection_reason(outcome.meta.rejection_reason);
    *response->mutable_replay() = ReplayFiguresToProto(outcome.meta.replay);
    if (!outcome.meta.baseline.empty()) {
      *response->mutable_baseline_replay() =
          ReplayFiguresToProto(outcome.meta.baseline_replay);
    }
  }
}

// What Train answers without waiting: the version serving now.
void FillServingSummary(const ServingModel& serving,
                        v1::TrainResponse* response) {
  response->set_model_version(serving.meta.version);
  response->set_feedback_count(serving.meta.feedback_count);
  response->set_datapoints(serving.meta.datapoints);
}

}  // namespace

void PersonalizationService::NotePromotion(const std::string& user_id,
                                           const TrainingOutcome& outcome) {
  if (!outcome.model_version.has_value() || outcome.unchanged) return;
  const bool prior = user_id == ModelStore::kPriorOwner;
  const char* result = outcome.meta.promoted ? "promoted" : "rejected";
  if (!prior) {
    metrics::Counter("taaco_model_promotions_total",
                     "Newly trained user models by whether they serve "
                     "(promoted) or were kept unserved (rejected)",
                     {{"outcome", result}})
        .Increment();
    if (!outcome.meta.promoted) {
      Log(LogLevel::kWarning, "model_not_promoted",
          {{"user", LoggedUserId(user_id)},
           {"version", std::to_string(*outcome.model_version)},
           {"reason", outcome.meta.rejection_reason}});
    }
  }
  if (options_.audit_log != nullptr) {
    AuditEntry entry;
    entry.time_unix_ms = absl::ToUnixMillis(absl::Now());
    entry.method = absl::StrCat(prior ? "prior_" : "model_", result);
    entry.caller_subject = "personalization";
    entry.caller_role = "service";
    if (!prior) entry.user_ref = options_.audit_log->UserRef(user_id);
    entry.outcome = "OK";
    options_.audit_log->Record(std::move(entry));
  }
}

absl::Status PersonalizationService::FillModelInfo(const std::string& user_id,
                                                   v1::ModelInfo* response) {
  response->set_user_id(user_id);
  response->set_training_in_progress(training_.InProgress(user_id));
  if (std::optional<TrainingQueue::Failure> failure =
          training_.LastFailure(user_id)) {
    response->set_last_training_error(failure->error);
    SetTimestamp(absl::ToUnixMillis(failure->when),
                 response->mutable_last_training_error_time());
    response->set_failed_training_attempts(failure->attempts);
  }
  absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
      registry_.Get(user_id);
  if (!serving.ok() && !absl::IsNotFound(serving.status())) {
    return serving.status();
  }
  ASSIGN_OR_RETURN(const std::vector<ModelMeta> versions,
                   store_->Versions(user_id));
  for (const ModelMeta& version : versions) {
    FillVersion(version, response->add_versions());
  }
  if (!serving.ok()) {
    // No version serves (the first one was not promoted over the prior):
    // what was trained is still shown.
    if (!versions.empty()) {
      FillVersion(versions.front(), response->mutable_latest_candidate());
    }
    return absl::OkStatus();
  }
  const ModelMeta& meta = (*serving)->meta;
  response->set_model_version(meta.version);
  response->set_feedback_count(meta.feedback_count);
  *response->mutable_vocabulary() =
      VocabularyToProto((*serving)->model->vocabulary());
  SetTimestamp(meta.trained_unix_ms, response->mutable_last_trained());
  response->set_train_loss(meta.train_loss);
  response->set_config(meta.config);
  response->set_serving_older_version(meta.older_than_stored);
  FillVersion(meta, response->mutable_serving());
  ASSIGN_OR_RETURN(const ServingVersion serving_version,
                   store_->ServingOf(user_id));
  response->set_pinned(serving_version.pinned &&
                       serving_version.version == meta.version);
  if (!versions.empty() && versions.front().version != meta.version) {
    FillVersion(versions.front(), response->mutable_latest_candidate());
  }
  return absl::OkStatus();
}

grpc::Status PersonalizationService::GetModelInfo(
    grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
    v1::ModelInfo* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetModelInfo,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    return FillModelInfo(request->user_id(), response);
  }());
}

grpc::Status PersonalizationService::RollbackModel(
    grpc::ServerContext* context, const v1::RollbackModelRequest* request,
    v1::ModelInfo* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kRollbackModel,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    if (request->version() <= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("version: must be positive, got ", request->version()));
    }
    {
      absl::MutexLock lock(&install_mutex_);
      ASSIGN_OR_RETURN(std::optional<ModelRecord> record,
                       store_->Version(request->user_id(), request->version()));
      if (!record.has_value()) {
        return absl::NotFoundError(absl::StrCat(
            "version: no stored model version ", request->version(),
            " (GetModelInfo lists the stored versions)"));
      }
      absl::StatusOr<std::unique_ptr<const ServedModel>> model =
          ServedModel::Load(record->blob, nullptr);
      if (!model.ok()) {
        return absl::FailedPreconditionError(
            absl::StrCat("version: stored version ", request->version(),
                         " cannot be loaded; choose another"));
      }
      RETURN_IF_ERROR(
          store_->Serve(request->user_id(), request->version(), true));
      record->meta.promoted = true;
      registry_.Install(
          request->user_id(),
          std::make_shared<ServingModel>(*std::move(model), record->meta));
      // Warm retrains continued from another version's weights.
      user_training_.Forget(request->user_id());
    }
    Log(LogLevel::kInfo, "model_rolled_back",
        {{"user", LoggedUserId(request->user_id())},
         {"version", std::to_string(request->version())}});
    return FillModelInfo(request->user_id(), response);
  }());
}

grpc::Status PersonalizationService::UnpinModel(
    grpc::ServerContext* context, const v1::UnpinModelRequest* request,
    v1::ModelInfo* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kUnpinModel,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(store_->Unpin(request->user_id()));
    std::shared_ptr<TrainingQueue::Waiter> waiter =
        training_.Schedule(request->user_id());
    if (request->wait()) RETURN_IF_ERROR(waiter->Wait().status());
    return FillModelInfo(request->user_id(), response);
  }());
}

grpc::Status PersonalizationService::DeleteModel(
    grpc::ServerContext* context, const v1::DeleteModelRequest* request,
    v1::DeleteModelResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kDeleteModel,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    absl::MutexLock lock(&install_mutex_);
    training_.NoteDeletion(request->user_id());
    user_training_.Forget(request->user_id());
    absl::StatusOr<int> deleted = store_->DeleteAll(request->user_id());
    if (!deleted.ok()) return deleted.status();
    registry_.Remove(request->user_id());
    response->set_versions_deleted(*deleted);
    return absl::OkStatus();
  }());
}

grpc::Status PersonalizationService::Train(grpc::ServerContext* context,
                                           const v1::TrainRequest* request,
                                           v1::TrainResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(
        AuthorizeCall(*context, auth::methods::kTrain, request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    std::shared_ptr<TrainingQueue::Waiter> waiter =
        training_.Schedule(request->user_id());
    if (request->wait()) {
      ASSIGN_OR_RETURN(const TrainingOutcome outcome, waiter->Wait());
      FillTrainResponse(outcome, response);
      return absl::OkStatus();
    }
    absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
        registry_.Get(request->user_id());
    if (serving.ok()) FillServingSummary(**serving, response);
    return absl::OkStatus();
  }());
}

grpc::Status PersonalizationService::TrainPrior(
    grpc::ServerContext* context, const v1::TrainPriorRequest* request,
    v1::TrainResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kTrainPrior, ""));
    std::shared_ptr<TrainingQueue::Waiter> waiter =
        prior_training_.Schedule(std::string(ModelStore::kPriorOwner));
    if (request->wait()) {
      ASSIGN_OR_RETURN(const TrainingOutcome outcome, waiter->Wait());
      FillTrainResponse(outcome, response);
      return absl::OkStatus();
    }
    if (std::shared_ptr<const ServingModel> prior = prior_.serving()) {
      FillServingSummary(*prior, response);
    }
    return absl::OkStatus();
  }());
}

}  // namespace taaco
