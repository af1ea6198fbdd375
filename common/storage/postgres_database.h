#ifndef TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_
#define TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "common/storage/sql_database.h"

struct pg_conn;

namespace taaco {

// SqlDatabase on a PostgreSQL server (or anything speaking its protocol),
// through libpq. Statements run when first stepped, or together in one
// round trip (RunPipelined, libpq's pipeline mode), with ?N placeholders
// sent as $N parameters (never spliced into the SQL); each SQL text is
// prepared once per connection. A lost connection is UNAVAILABLE for the
// call that met it and is re-established by the next transaction.
class PostgresDatabase final : public SqlDatabase {
 public:
  // Connects to `url` and applies the pending `migrations` of `name` in
  // one transaction, under an advisory lock, so that replicas starting
  // together migrate once.
  static absl::StatusOr<std::unique_ptr<PostgresDatabase>> Open(
      const std::string& url, const std::string& name,
      const std::vector<std::string>& migrations);
  ~PostgresDatabase() override;

  SqlDialect dialect() const override { return SqlDialect::kPostgres; }
  absl::StatusOr<SqlStatement> Prepare(absl::string_view sql) override;
  absl::Status Execute(absl::string_view sql) override;
  absl::Status RunPipelined(
      absl::Span<SqlStatement* const> statements) override;
  absl::Status Begin() override;
  absl::Status Commit() override { return Execute("COMMIT"); }
  void Rollback() override;
  bool InTransaction() const override;
  // Nothing to do in the engine itself: deleted rows disappear at the next
  // VACUUM, and its write-ahead log and backups are the operator's.
  absl::Status ScrubDeletedRows() override { return absl::OkStatus(); }
  absl::Status CheckHealth() override;
  absl::StatusOr<bool> TryLock(LockSpace space, absl::string_view key) override;
  absl::Status Unlock(LockSpace space, absl::string_view key) override;
  absl::StatusOr<std::optional<SqlStatement>> PrepareLockUntilCommit(
      LockSpace space, absl::string_view key) override;
  absl::Status RelaxCommitDurability() override {
    return Execute("SET synchronous_commit = off");
  }

  // For the statements this database makes: the name `sql` is prepared
  // under on this connection, preparing it on first use; empty: run it
  // unnamed.
  absl::StatusOr<std::string> PreparedName(const std::string& sql,
                                           int parameters);
  // After the server forgot the names (a pooler switched connections).
  void ForgetPrepared();

 private:
  static constexpr size_t kMaxPreparedStatements = 256;

  explicit PostgresDatabase(pg_conn* connection) : connection_(connection) {}
  absl::Status Migrate(const std::string& name,
                       const std::vector<std::string>& migrations);
  // Reconnects if the connection was lost.
  absl::Status EnsureConnected();

  pg_conn* connection_;
  // SQL text -> name of its prepared statement on this connection.
  absl::flat_hash_map<std::string, std::string> prepared_;
  int64_t prepared_serial_ = 0;
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_
