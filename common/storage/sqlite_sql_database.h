#ifndef TAACO_COMMON_STORAGE_SQLITE_SQL_DATABASE_H_
#define TAACO_COMMON_STORAGE_SQLITE_SQL_DATABASE_H_

#include <memory>
#include <string>
#include <vector>

#include "common/storage/sql_database.h"
#include "common/storage/sqlite_database.h"

namespace taaco {

// SqlDatabase on an SQLite file (SqliteDatabase underneath).
class SqliteSqlDatabase final : public SqlDatabase {
 public:
  static absl::StatusOr<std::unique_ptr<SqliteSqlDatabase>> Open(
      const std::string& path, const std::vector<std::string>& migrations);

  SqlDialect dialect() const override { return SqlDialect::kSqlite; }
  absl::StatusOr<SqlStatement> Prepare(absl::string_view sql) override;
  absl::Status Execute(absl::string_view sql) override {
    return database_->Execute(sql);
  }
  absl::Status Begin() override { return database_->Begin(); }
  absl::Status Commit() override { return database_->Commit(); }
  void Rollback() override { database_->Rollback(); }
  bool InTransaction() const override { return database_->InTransaction(); }
  absl::Status ScrubDeletedRows() override {
    return database_->ScrubWriteAheadLog();
  }
  absl::Status CheckHealth() override { return database_->CheckHealth(); }
  absl::Status RelaxCommitDurability() override {
    return database_->Execute(
        "PRAGMA synchronous=NORMAL; PRAGMA wal_autocheckpoint=10000");
  }

 protected:
  void AfterFailedWrite() override { database_->ReopenBeforeNextUse(); }

 private:
  explicit SqliteSqlDatabase(std::unique_ptr<SqliteDatabase> database)
      : database_(std::move(database)) {}
  std::unique_ptr<SqliteDatabase> database_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQLITE_SQL_DATABASE_H_
