#include "common/storage/sql_database.h"

#include "common/storage/postgres_database.h"
#include "common/storage/sqlite_sql_database.h"

namespace taaco {

absl::Status SqlDatabase::RunPipelined(
    absl::Span<SqlStatement* const> statements) {
  for (SqlStatement* statement : statements) {
    if (absl::Status s = statement->impl().Start(); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::StatusOr<bool> SqlDatabase::TryLock(LockSpace, absl::string_view) {
  return true;
}

absl::Status SqlDatabase::Unlock(LockSpace, absl::string_view) {
  return absl::OkStatus();
}

absl::StatusOr<std::optional<SqlStatement>> SqlDatabase::PrepareLockUntilCommit(
    LockSpace, absl::string_view) {
  return std::nullopt;
}

absl::Status SqlDatabase::LockUntilCommit(LockSpace space,
                                          absl::string_view key) {
  absl::StatusOr<std::optional<SqlStatement>> lock =
      PrepareLockUntilCommit(space, key);
  if (!lock.ok()) return lock.status();
  return lock->has_value() ? (*lock)->Run() : absl::OkStatus();
}

void SqlDatabase::ReportWrite(const absl::Status& outcome) {
  if (!outcome.ok()) AfterFailedWrite();
  if (outcome.ok() == writable_) return;
  writable_ = outcome.ok();
  if (write_listener_) write_listener_(writable_);
}

absl::StatusOr<std::unique_ptr<SqlDatabase>> OpenSqlDatabase(
    const std::string& spec, const SqlMigrations& migrations) {
  if (IsPostgresSpec(spec)) {
    absl::StatusOr<std::unique_ptr<PostgresDatabase>> database =
        PostgresDatabase::Open(spec, migrations.name, migrations.postgres);
    if (!database.ok()) return database.status();
    return std::unique_ptr<SqlDatabase>(*std::move(database));
  }
  absl::StatusOr<std::unique_ptr<SqliteSqlDatabase>> database =
      SqliteSqlDatabase::Open(spec, migrations.sqlite);
  if (!database.ok()) return database.status();
  return std::unique_ptr<SqlDatabase>(*std::move(database));
}

}  // namespace taaco
