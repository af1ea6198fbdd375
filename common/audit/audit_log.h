#ifndef TAACO_COMMON_AUDIT_AUDIT_LOG_H_
#define TAACO_COMMON_AUDIT_AUDIT_LOG_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/storage/sql_database.h"
#include "common/storage/time_ordered_page.h"
#include "common/util/bounded_batch_writer.h"
#include "common/util/periodic_task.h"

namespace taaco {

// One audited call: who did what to whose data, and how it ended. Never
// the payload, never a token.
struct AuditEntry {
  std::string event_id;  // set by Record
  int64_t time_unix_ms = 0;
  std::string method;
  std::string caller_subject;
  std::string caller_role;
  std::string user_ref;  // AuditLog::UserRef of the user the call named
  std::string outcome;   // a gRPC status code's name
};

// A service's append-only audit log, in the service's own database (an
// SQLite file, or PostgreSQL shared by replicas, where the services may
// share one database: each lists only its own entries). Nothing edits or
// deletes an entry but retention. Recording never blocks the call being
// audited: entries are written in batches by a thread of their own from a
// bounded queue, and an entry that finds the queue full is dropped and
// counted (taaco_audit_events_dropped_total). Thread-safe.
class AuditLog {
 public:
  // The tables, created by each service's own migrations (IF NOT EXISTS,
  // so that a PostgreSQL database the services share gets them once).
  static std::string Schema(SqlDialect dialect);

  struct Options {
    std::string service;  // e.g. "feedback-ingest"
    absl::Duration retention = absl::Hours(24 * 400);
    size_t queue_capacity = 65536;
    // How often expired entries are deleted, and how many at most per pass.
    absl::Duration expiry_interval = absl::Minutes(10);
    int expiry_batch = 10000;
  };
  // `database` is a connection of the audit log's own, its schema migrated.
  static absl::StatusOr<std::unique_ptr<AuditLog>> Open(
      std::unique_ptr<SqlDatabase> database, Options options);
  ~AuditLog();

  // How entries name a user: a keyed pseudonym (KeyedPseudonym, with a key
  // kept in the database), never the id, so that the log survives the
  // user's deletion without naming them; empty for no user.
  std::string UserRef(absl::string_view user_id) const;

  // Queues `entry` (its event_id and, if unset, its time are filled in).
  void Record(AuditEntry entry);
  // Waits until everything recorded so far is written (tests, shutdown).
  void Flush();
  const std::string& service() const { return options_.service; }

  struct Page {
    std::vector<AuditEntry> entries;  // newest first
    std::string next_page_token;      // empty on the last page
  };
  // This service's entries in `window`, of the user `user_id` if non-empty.
  absl::StatusOr<Page> List(const TimeWindow& window,
                            const std::string& user_id, int page_size,
                            const std::string& page_token);
  // One pass of retention: deletes at most expiry_batch entries older than
  // the retention; returns how many.
  absl::StatusOr<int> ExpireOnce();

 private:
  AuditLog(std::unique_ptr<SqlDatabase> database, Options options,
           std::string pseudonym_key);
  void WriteBatch(std::vector<AuditEntry>& batch);

  const Options options_;
  const std::string pseudonym_key_;
  absl::Mutex mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(mutex_);
  // Last: stopped (and drained) before the database closes.
  BoundedBatchWriter<AuditEntry> writer_;
  std::unique_ptr<PeriodicTask> expiry_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_AUDIT_AUDIT_LOG_H_
