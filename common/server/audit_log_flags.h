#ifndef TAACO_COMMON_SERVER_AUDIT_LOG_FLAGS_H_
#define TAACO_COMMON_SERVER_AUDIT_LOG_FLAGS_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/audit/audit_log.h"
#include "common/storage/sql_database.h"

namespace taaco {

// The service's audit log on a connection of its own to `spec` (the
// service's --db, whose `schema` includes the audit table), kept for
// --audit_retention.
absl::StatusOr<std::unique_ptr<AuditLog>> OpenAuditLogFromFlags(
    const std::string& spec, const SqlMigrations& schema,
    const std::string& service);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_AUDIT_LOG_FLAGS_H_
