#ifndef TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_
#define TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_

#include <memory>
#include <string>
#include <vector>

#include "common/storage/sql_database.h"

struct pg_conn;

namespace taaco {

// SqlDatabase on a PostgreSQL server (or anything speaking its protocol),
// through libpq. Statements run when first stepped, with ?N placeholders
// sent as $N parameters (never spliced into the SQL). A lost connection
// is UNAVAILABLE for the call that met it and is re-established by the
// next transaction.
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
  absl::Status Begin() override;
  absl::Status Commit() override { return Execute("COMMIT"); }
  void Rollback() override;
  bool InTransaction() const override;
  // Nothing to do in the engine itself: deleted rows disappear at the next
  // VACUUM, and its write-ahead log and backups are the operator's.
  absl::Status ScrubDeletedRows() override { return absl::OkStatus(); }
  absl::Status CheckHealth() override;

 private:
  explicit PostgresDatabase(pg_conn* connection) : connection_(connection) {}
  absl::Status Migrate(const std::string& name,
                       const std::vector<std::string>& migrations);
  // Reconnects if the connection was lost.
  absl::Status EnsureConnected();

  pg_conn* connection_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_POSTGRES_DATABASE_H_
