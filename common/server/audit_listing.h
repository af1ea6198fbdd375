#ifndef TAACO_COMMON_SERVER_AUDIT_LISTING_H_
#define TAACO_COMMON_SERVER_AUDIT_LISTING_H_

#include "absl/status/status.h"
#include "common/audit/audit_log.h"
#include "taaco/v1/common.pb.h"

namespace taaco {

// The body of every service's ListAuditEvents (after the role check):
// validates the request (INVALID_ARGUMENT naming the field) and reads one
// page of `log`. FAILED_PRECONDITION if the service keeps no audit log.
absl::Status ListAuditEvents(AuditLog* log,
                             const v1::ListAuditEventsRequest& request,
                             v1::ListAuditEventsResponse* response);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_AUDIT_LISTING_H_
