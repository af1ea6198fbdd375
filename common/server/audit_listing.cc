#include "common/server/audit_listing.h"

#include "common/api/limits.h"
#include "common/api/request_validation.h"
#include "common/util/status_macros.h"
#include "google/protobuf/util/time_util.h"

namespace taaco {

absl::Status ListAuditEvents(AuditLog* log,
                             const v1::ListAuditEventsRequest& request,
                             v1::ListAuditEventsResponse* response) {
  if (!request.user_id().empty()) {
    RETURN_IF_ERROR(ValidateId(request.user_id(), "user_id"));
  }
  ASSIGN_OR_RETURN(const int page_size,
                   ValidatePageSize(request.page_size(), 100,
                                    limits::kAuditPageSize, "page_size"));
  ASSIGN_OR_RETURN(
      const TimeRangeMillis range,
      ValidateTimeRange(
          request.has_start_time() ? &request.start_time() : nullptr,
          request.has_end_time() ? &request.end_time() : nullptr));
  if (log == nullptr) {
    return absl::FailedPreconditionError("this service keeps no audit log");
  }
  ASSIGN_OR_RETURN(
      AuditLog::Page page,
      log->List({range.start_unix_ms, range.end_unix_ms}, request.user_id(),
                page_size, request.page_token()));
  for (const AuditEntry& entry : page.entries) {
    v1::AuditEvent* event = response->add_events();
    *event->mutable_time() =
        google::protobuf::util::TimeUtil::MillisecondsToTimestamp(
            entry.time_unix_ms);
    event->set_service(log->service());
    event->set_method(entry.method);
    event->set_caller_subject(entry.caller_subject);
    event->set_caller_role(entry.caller_role);
    event->set_user_ref(entry.user_ref);
    event->set_outcome(entry.outcome);
  }
  response->set_next_page_token(page.next_page_token);
  return absl::OkStatus();
}

}  // namespace taaco
