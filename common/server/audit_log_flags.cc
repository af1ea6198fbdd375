#include "common/server/audit_log_flags.h"

#include "absl/flags/flag.h"
#include "absl/time/time.h"
#include "common/util/status_macros.h"

ABSL_FLAG(absl::Duration, audit_retention, absl::Hours(24 * 400),
          "How long the audit log keeps an entry (who changed, deleted or, "
          "as an operator, read whose data); 0 keeps every entry");

namespace taaco {

absl::StatusOr<std::unique_ptr<AuditLog>> OpenAuditLogFromFlags(
    const std::string& spec, const SqlMigrations& schema,
    const std::string& service) {
  ASSIGN_OR_RETURN(std::unique_ptr<SqlDatabase> database,
                   OpenSqlDatabase(spec, schema));
  AuditLog::Options options;
  options.service = service;
  options.retention = absl::GetFlag(FLAGS_audit_retention);
  return AuditLog::Open(std::move(database), options);
}

}  // namespace taaco
