// PersonalizationService's decision journal RPCs and its audit log: what
// the robots were told, read back with their corrections.
#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/grpc_status.h"
#include "common/api/limits.h"
#include "common/api/request_validation.h"
#include "common/auth/method_names.h"
#include "common/server/audit_listing.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "services/personalization/personalization_service.h"

namespace taaco {

void PersonalizationService::RecordDecision(const std::string& user_id,
                                            const std::string& caller_subject,
                                            const v1::Task& task,
                                            const v1::WorldState& state,
                                            v1::PredictResponse* response) {
  if (options_.journal == nullptr) return;
  options_.journal->Record(user_id, absl::ToUnixMillis(absl::Now()),
                           caller_subject, task, state, *response);
}

absl::Status PersonalizationService::CheckJournal() const {
  if (options_.journal != nullptr) return absl::OkStatus();
  return absl::FailedPreconditionError(
      "this service records no decisions (--decision_journal=false)");
}

absl::Status PersonalizationService::AddCorrections(
    const std::string& user_id, std::vector<v1::Decision*> decisions) {
  if (decisions.empty()) return absl::OkStatus();
  v1::ListCorrectionsRequest request;
  request.set_user_id(user_id);
  absl::flat_hash_map<std::string, v1::Decision*> by_id;
  for (v1::Decision* decision : decisions) {
    request.add_decision_ids(decision->decision_id());
    by_id[decision->decision_id()] = decision;
  }
  grpc::ClientContext context;
  context.set_deadline(
      absl::ToChronoTime(absl::Now() + options_.corrections_deadline));
  v1::ListCorrectionsResponse response;
  const grpc::Status status =
      feedback_->ListCorrections(&context, request, &response);
  if (!status.ok()) {
    // The decisions are still what the robot was told: they are answered,
    // marked as not knowing their corrections.
    Log(LogLevel::kWarning, "corrections_unknown",
        {{"code", std::to_string(static_cast<int>(status.error_code()))}});
    for (v1::Decision* decision : decisions) {
      decision->set_corrections_unknown(true);
    }
    return absl::OkStatus();
  }
  for (const v1::Correction& correction : response.corrections()) {
    auto found = by_id.find(correction.decision_id());
    if (found == by_id.end()) continue;
    found->second->add_correction_feedback_ids(correction.feedback_id());
  }
  return absl::OkStatus();
}

grpc::Status PersonalizationService::ListDecisions(
    grpc::ServerContext* context, const v1::ListDecisionsRequest* request,
    v1::ListDecisionsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kListDecisions,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    ASSIGN_OR_RETURN(const int page_size,
                     ValidatePageSize(request->page_size(), 100,
                                      limits::kDecisionPageSize, "page_size"));
    ASSIGN_OR_RETURN(
        const TimeRangeMillis range,
        ValidateTimeRange(
            request->has_start_time() ? &request->start_time() : nullptr,
            request->has_end_time() ? &request->end_time() : nullptr));
    RETURN_IF_ERROR(CheckJournal());
    ASSIGN_OR_RETURN(
        DecisionJournal::Page page,
        options_.journal->List(request->user_id(),
                               {range.start_unix_ms, range.end_unix_ms},
                               page_size, request->page_token()));
    std::vector<v1::Decision*> listed;
    for (v1::Decision& decision : page.decisions) {
      *response->add_decisions() = std::move(decision);
      listed.push_back(
          response->mutable_decisions(response->decisions_size() - 1));
    }
    RETURN_IF_ERROR(AddCorrections(request->user_id(), listed));
    response->set_next_page_token(page.next_page_token);
    return absl::OkStatus();
  }());
}

grpc::Status PersonalizationService::GetDecision(
    grpc::ServerContext* context, const v1::GetDecisionRequest* request,
    v1::Decision* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kGetDecision,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    RETURN_IF_ERROR(ValidateId(request->decision_id(), "decision_id"));
    RETURN_IF_ERROR(CheckJournal());
    ASSIGN_OR_RETURN(*response, options_.journal->Get(request->user_id(),
                                                      request->decision_id()));
    if (request->without_corrections()) return absl::OkStatus();
    return AddCorrections(request->user_id(), {response});
  }());
}

grpc::Status PersonalizationService::DeleteDecisions(
    grpc::ServerContext* context, const v1::DeleteDecisionsRequest* request,
    v1::DeleteDecisionsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(*context, auth::methods::kDeleteDecisions,
                                  request->user_id()));
    RETURN_IF_ERROR(ValidateId(request->user_id(), "user_id"));
    if (options_.journal == nullptr) return absl::OkStatus();  // none kept
    ASSIGN_OR_RETURN(const int deleted,
                     options_.journal->DeleteUser(request->user_id()));
    response->set_decisions_deleted(deleted);
    return absl::OkStatus();
  }());
}

grpc::Status PersonalizationService::ListAuditEvents(
    grpc::ServerContext* context, const v1::ListAuditEventsRequest* request,
    v1::ListAuditEventsResponse* response) {
  return ToGrpcStatus([&]() -> absl::Status {
    RETURN_IF_ERROR(AuthorizeCall(
        *context, auth::methods::kListPersonalizationAuditEvents, ""));
    return taaco::ListAuditEvents(options_.audit_log, *request, response);
  }());
}

}  // namespace taaco
