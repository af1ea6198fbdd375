#include "common/storage/sql_transaction.h"

namespace taaco {

absl::StatusOr<SqlTransaction> SqlTransaction::Begin(SqlDatabase& database) {
  if (absl::Status begun = database.Begin(); !begun.ok()) return begun;
  return SqlTransaction(&database);
}

SqlTransaction::~SqlTransaction() {
  // The engine may have ended it already (SQLite after a full disk).
  if (database_ != nullptr && database_->InTransaction()) {
    database_->Rollback();
  }
}

absl::Status SqlTransaction::Commit() {
  SqlDatabase* database = database_;
  database_ = nullptr;
  absl::Status committed = database->Commit();
  if (!committed.ok() && database->InTransaction()) database->Rollback();
  return committed;
}

}  // namespace taaco
