#ifndef TAACO_COMMON_STORAGE_SQL_TRANSACTION_H_
#define TAACO_COMMON_STORAGE_SQL_TRANSACTION_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/storage/sql_database.h"

namespace taaco {

// A write transaction that rolls back when it goes out of scope uncommitted,
// so that no early return leaves one open. Reporting how writes ended
// (SqlDatabase::ReportWrite) stays with the owner, who knows which failures
// were the engine's.
class SqlTransaction {
 public:
  static absl::StatusOr<SqlTransaction> Begin(SqlDatabase& database);

  SqlTransaction(SqlTransaction&& other) noexcept : database_(other.database_) {
    other.database_ = nullptr;
  }
  SqlTransaction& operator=(SqlTransaction&&) = delete;
  ~SqlTransaction();

  // Ends it; a failed commit is rolled back too.
  absl::Status Commit();

 private:
  explicit SqlTransaction(SqlDatabase* database) : database_(database) {}
  SqlDatabase* database_;  // null once committed or rolled back
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQL_TRANSACTION_H_
