#ifndef TAACO_COMMON_STORAGE_SQL_DATABASE_H_
#define TAACO_COMMON_STORAGE_SQL_DATABASE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "common/storage/lock_space.h"

namespace taaco {

// The SQL engines a service's state can live in: an embedded SQLite file
// (one process), or a PostgreSQL server (any number of replicas).
enum class SqlDialect { kSqlite, kPostgres };

// What one engine's statement does; SqlStatement wraps it.
class SqlStatementImpl {
 public:
  virtual ~SqlStatementImpl() = default;
  virtual void Bind(int index, int64_t value) = 0;
  virtual void Bind(int index, double value) = 0;
  virtual void Bind(int index, absl::string_view text) = 0;
  virtual void BindBlob(int index, absl::string_view bytes) = 0;
  virtual absl::StatusOr<bool> Step() = 0;
  virtual absl::Status Run() = 0;
  // Executes now; the next Step returns the first row (RunPipelined).
  virtual absl::Status Start() = 0;
  virtual void Reset() = 0;
  virtual int64_t ColumnInt(int column) const = 0;
  virtual double ColumnDouble(int column) const = 0;
  virtual std::string ColumnText(int column) const = 0;
  virtual std::string ColumnBlob(int column) const = 0;
};

// A prepared statement of either engine. Parameters are written ?1, ?2, ...
// in the SQL and bound 1-based; columns are 0-based.
class SqlStatement {
 public:
  explicit SqlStatement(std::unique_ptr<SqlStatementImpl> impl)
      : impl_(std::move(impl)) {}

  SqlStatement& Bind(int index, int64_t value) {
    impl_->Bind(index, value);
    return *this;
  }
  SqlStatement& Bind(int index, double value) {
    impl_->Bind(index, value);
    return *this;
  }
  SqlStatement& Bind(int index, absl::string_view text) {
    impl_->Bind(index, text);
    return *this;
  }
  SqlStatement& BindBlob(int index, absl::string_view bytes) {
    impl_->BindBlob(index, bytes);
    return *this;
  }
  // Advances: true with a row, false when done.
  absl::StatusOr<bool> Step() { return impl_->Step(); }
  // Runs to completion, ignoring rows (after Step: finishes it).
  absl::Status Run() { return impl_->Run(); }
  // Steps to the end; how many rows it returned (of a DELETE ...
  // RETURNING: how many it deleted).
  absl::StatusOr<int> CountRows() {
    for (int rows = 0;; ++rows) {
      absl::StatusOr<bool> row = Step();
      if (!row.ok()) return row.status();
      if (!*row) return rows;
    }
  }
  // Makes the statement reusable with new bindings.
  void Reset() { impl_->Reset(); }
  int64_t ColumnInt(int column) const { return impl_->ColumnInt(column); }
  double ColumnDouble(int column) const { return impl_->ColumnDouble(column); }
  std::string ColumnText(int column) const { return impl_->ColumnText(column); }
  std::string ColumnBlob(int column) const { return impl_->ColumnBlob(column); }

  // For the engine that made the statement.
  SqlStatementImpl& impl() { return *impl_; }

 private:
  std::unique_ptr<SqlStatementImpl> impl_;
};

// One connection to a service's database with a versioned schema. Not
// thread-safe: owners serialize access.
class SqlDatabase {
 public:
  virtual ~SqlDatabase() = default;

  virtual SqlDialect dialect() const = 0;
  // True where other processes (replicas) may write the same database, so
  // that what one holds in memory must be checked against it.
  bool shared() const { return dialect() == SqlDialect::kPostgres; }
  virtual absl::StatusOr<SqlStatement> Prepare(absl::string_view sql) = 0;
  // Runs one or more statements without parameters or results.
  virtual absl::Status Execute(absl::string_view sql) = 0;
  // Runs `statements` (made by this database) in order, sent together
  // where the engine is across a network: PostgreSQL gets them in one
  // round trip (pipeline mode), not one each. Their rows are then read with
  // Step. Returns the first failure; the statements after it did not run.
  virtual absl::Status RunPipelined(absl::Span<SqlStatement* const> statements);
  // A write transaction (SQLite takes the write lock at once).
  virtual absl::Status Begin() = 0;
  virtual absl::Status Commit() = 0;
  virtual void Rollback() = 0;
  // False once the engine ended a transaction by itself (SQLite after a
  // full disk or an I/O error).
  virtual bool InTransaction() const = 0;
  // Makes deleted rows unrecoverable from the engine's own files where the
  // engine allows it (SQLite: its write-ahead log); see the operations
  // guide for PostgreSQL.
  virtual absl::Status ScrubDeletedRows() = 0;
  // Fails when the database became unusable.
  virtual absl::Status CheckHealth() = 0;

  // Named locks on the work of one key in `space`, shared by every process
  // using the database (PostgreSQL: advisory locks). An SQLite file has a
  // single writing process, so they are granted at once there.
  //
  // Held until Unlock or the connection's end; false while another
  // connection holds it.
  virtual absl::StatusOr<bool> TryLock(LockSpace space, absl::string_view key);
  virtual absl::Status Unlock(LockSpace space, absl::string_view key);
  // Waits for the lock and holds it until the current transaction ends.
  absl::Status LockUntilCommit(LockSpace space, absl::string_view key);
  // The statement LockUntilCommit runs, to send in a pipeline
  // (RunPipelined); nullopt where nothing needs to run.
  virtual absl::StatusOr<std::optional<SqlStatement>> PrepareLockUntilCommit(
      LockSpace space, absl::string_view key);
  // For data that may lose its last moments to a power failure (never
  // acknowledged feedback), written at a high rate: this connection's
  // commits stop waiting for the disk (SQLite: synchronous=NORMAL, and its
  // commits checkpoint the log only past 10,000 pages instead of 1,000, so
  // that pages rewritten by many commits reach the file once, with fewer
  // flushes; both until the connection is reopened; PostgreSQL:
  // synchronous_commit off). Transactions stay atomic.
  virtual absl::Status RelaxCommitDurability() = 0;

  // Whether writes get through: the owner reports how each of its writes
  // to the engine ended (OK, or the engine's error: a full disk, an I/O
  // error, a lost server; never a caller's mistake), and `listener` hears
  // each change, e.g. to take the service's storage health entry down
  // until a write succeeds again. Called with the owner's serialization.
  void ReportWrite(const absl::Status& outcome);
  void set_write_listener(std::function<void(bool writable)> listener) {
    write_listener_ = std::move(listener);
  }

 protected:
  // What an engine does after a failed write beyond reporting it (SQLite:
  // a connection that hit a full disk stays broken, so it is reopened).
  virtual void AfterFailedWrite() {}

 private:
  bool writable_ = true;
  std::function<void(bool)> write_listener_;
};

// Migrations per engine: element i brings a schema at version i to i + 1.
// `name` keys the schema's version in PostgreSQL, where several services
// may share one database.
struct SqlMigrations {
  std::string name;
  std::vector<std::string> sqlite;
  std::vector<std::string> postgres;
};

// `spec` is a SQLite file path, or a PostgreSQL connection URL
// ("postgresql://..." or "postgres://..."). Applies the pending migrations.
absl::StatusOr<std::unique_ptr<SqlDatabase>> OpenSqlDatabase(
    const std::string& spec, const SqlMigrations& migrations);

// True if `spec` names a PostgreSQL server.
bool IsPostgresSpec(absl::string_view spec);

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQL_DATABASE_H_
