#include "common/audit/audit_log.h"

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/metrics/metrics_registry.h"
#include "common/storage/sql_transaction.h"
#include "common/util/random_id.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "common/util/user_pseudonym.h"

namespace taaco {
namespace {

prometheus::Counter& AuditCounter(const std::string& service,
                                  const char* result) {
  return metrics::Counter(
      "taaco_audit_events_total",
      "Audit log entries by result: written, dropped (the queue was full) or "
      "failed (the write failed in the engine)",
      {{"service", service}, {"result", result}});
}

constexpr char kColumns[] =
    "event_id, time_unix_ms, method, caller_subject, caller_role, user_ref,"
    " outcome";

}  // namespace

std::string AuditLog::Schema(SqlDialect dialect) {
  // The engines differ only in the name of a 64-bit integer.
  const char* integer = dialect == SqlDialect::kPostgres ? "BIGINT" : "INTEGER";
  return absl::StrCat(
      "CREATE TABLE IF NOT EXISTS audit_events ("
      "  event_id TEXT PRIMARY KEY, service TEXT NOT NULL,"
      "  time_unix_ms ",
      integer,
      " NOT NULL, method TEXT NOT NULL,"
      "  caller_subject TEXT NOT NULL, caller_role TEXT NOT NULL,"
      "  user_ref TEXT NOT NULL, outcome TEXT NOT NULL);"
      "CREATE INDEX IF NOT EXISTS audit_events_by_time"
      "  ON audit_events (service, time_unix_ms, event_id);"
      "CREATE INDEX IF NOT EXISTS audit_events_by_user"
      "  ON audit_events (service, user_ref, time_unix_ms, event_id);"
      "CREATE TABLE IF NOT EXISTS audit_keys ("
      "  id INTEGER PRIMARY KEY CHECK (id = 1), pseudonym_key TEXT NOT NULL);");
}

absl::StatusOr<std::unique_ptr<AuditLog>> AuditLog::Open(
    std::unique_ptr<SqlDatabase> database, Options options) {
  // One key per database, made by whichever service or replica comes
  // first, so that a user's pseudonym is the same in every entry.
  ASSIGN_OR_RETURN(
      SqlStatement insert,
      database->Prepare("INSERT INTO audit_keys (id, pseudonym_key)"
                        " VALUES (1, ?1) ON CONFLICT (id) DO NOTHING"));
  RETURN_IF_ERROR(insert.Bind(1, RandomId("")).Run());
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database->Prepare("SELECT pseudonym_key FROM audit_keys WHERE id = 1"));
  ASSIGN_OR_RETURN(const bool row, select.Step());
  if (!row) return absl::InternalError("audit log: no pseudonym key stored");
  std::string key = select.ColumnText(0);
  RETURN_IF_ERROR(select.Run());
  return std::unique_ptr<AuditLog>(
      new AuditLog(std::move(database), std::move(options), std::move(key)));
}

AuditLog::AuditLog(std::unique_ptr<SqlDatabase> database, Options options,
                   std::string pseudonym_key)
    : options_(std::move(options)),
      pseudonym_key_(std::move(pseudonym_key)),
      database_(std::move(database)),
      writer_({.capacity = options_.queue_capacity, .max_batch = 512},
              [this](std::vector<AuditEntry>& batch) { WriteBatch(batch); }) {
  if (options_.retention > absl::ZeroDuration()) {
    expiry_ = std::make_unique<PeriodicTask>(options_.expiry_interval, [this] {
      if (absl::StatusOr<int> expired = ExpireOnce(); !expired.ok()) {
        Log(LogLevel::kWarning, "audit_expiry_failed",
            {{"service", options_.service},
             {"error", std::string(expired.status().message())}});
      }
    });
  }
}

AuditLog::~AuditLog() = default;

std::string AuditLog::UserRef(absl::string_view user_id) const {
  return user_id.empty() ? "" : KeyedPseudonym(pseudonym_key_, user_id);
}

void AuditLog::Record(AuditEntry entry) {
  entry.event_id = RandomId("aud_");
  if (entry.time_unix_ms == 0)
    entry.time_unix_ms = absl::ToUnixMillis(absl::Now());
  if (!writer_.TryPush(entry))
    AuditCounter(options_.service, "dropped").Increment();
}

void AuditLog::Flush() { writer_.Flush(); }

void AuditLog::WriteBatch(std::vector<AuditEntry>& batch) {
  absl::MutexLock lock(&mutex_);
  absl::Status status = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(SqlTransaction transaction,
                     SqlTransaction::Begin(*database_));
    for (const AuditEntry& entry : batch) {
      ASSIGN_OR_RETURN(SqlStatement insert,
                       database_->Prepare(absl::StrCat(
                           "INSERT INTO audit_events (service, ", kColumns,
                           ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)")));
      insert.Bind(1, options_.service)
          .Bind(2, entry.event_id)
          .Bind(3, entry.time_unix_ms)
          .Bind(4, entry.method)
          .Bind(5, entry.caller_subject)
          .Bind(6, entry.caller_role)
          .Bind(7, entry.user_ref)
          .Bind(8, entry.outcome);
      RETURN_IF_ERROR(insert.Run());
    }
    return transaction.Commit();
  }();
  database_->ReportWrite(status);
  if (!status.ok()) {
    Log(LogLevel::kError, "audit_write_failed",
        {{"service", options_.service},
         {"entries", std::to_string(batch.size())},
         {"error", std::string(status.message())}});
  }
  AuditCounter(options_.service, status.ok() ? "written" : "failed")
      .Increment(static_cast<double>(batch.size()));
}

absl::StatusOr<AuditLog::Page> AuditLog::List(const TimeWindow& window,
                                              const std::string& user_id,
                                              int page_size,
                                              const std::string& page_token) {
  PagePosition after;
  if (!page_token.empty()) {
    ASSIGN_OR_RETURN(after, ParsePageToken(page_token));
  }
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(SqlStatement select,
                   database_->Prepare(absl::StrCat(
                       "SELECT ", kColumns,
                       " FROM audit_events WHERE service = ?1"
                       " AND time_unix_ms >= ?2 AND time_unix_ms < ?3"
                       " AND (?4 = '' OR user_ref = ?4)"
                       " AND (time_unix_ms, event_id) < (?5, ?6)"
                       " ORDER BY time_unix_ms DESC, event_id DESC LIMIT ?7")));
  select.Bind(1, options_.service)
      .Bind(2, window.start_unix_ms)
      .Bind(3, window.end_unix_ms)
      .Bind(4, UserRef(user_id))
      .Bind(5, after.unix_ms)
      .Bind(6, after.id)
      .Bind(7, static_cast<int64_t>(page_size) + 1);
  Page page;
  while (true) {
    ASSIGN_OR_RETURN(const bool row, select.Step());
    if (!row) break;
    AuditEntry entry;
    entry.event_id = select.ColumnText(0);
    entry.time_unix_ms = select.ColumnInt(1);
    entry.method = select.ColumnText(2);
    entry.caller_subject = select.ColumnText(3);
    entry.caller_role = select.ColumnText(4);
    entry.user_ref = select.ColumnText(5);
    entry.outcome = select.ColumnText(6);
    page.entries.push_back(std::move(entry));
  }
  if (static_cast<int>(page.entries.size()) > page_size) {
    page.entries.resize(page_size);
    page.next_page_token = PageToken(
        {page.entries.back().time_unix_ms, page.entries.back().event_id});
  }
  return page;
}

absl::StatusOr<int> AuditLog::ExpireOnce() {
  const int64_t cutoff = absl::ToUnixMillis(absl::Now() - options_.retention);
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(SqlStatement expire,
                   database_->Prepare(
                       "DELETE FROM audit_events WHERE event_id IN ("
                       " SELECT event_id FROM audit_events WHERE service = ?1"
                       " AND time_unix_ms < ?2 ORDER BY time_unix_ms LIMIT ?3)"
                       " RETURNING event_id"));
  absl::StatusOr<int> deleted =
      expire.Bind(1, options_.service)
          .Bind(2, cutoff)
          .Bind(3, static_cast<int64_t>(options_.expiry_batch))
          .CountRows();
  database_->ReportWrite(deleted.status());
  return deleted;
}

}  // namespace taaco
