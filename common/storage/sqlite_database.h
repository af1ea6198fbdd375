#ifndef TAACO_COMMON_STORAGE_SQLITE_DATABASE_H_
#define TAACO_COMMON_STORAGE_SQLITE_DATABASE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/storage/sqlite_statement.h"

struct sqlite3;

namespace taaco {

// One SQLite connection in WAL mode with a versioned schema. Not
// thread-safe: owners serialize access (every service keeps one writer
// connection behind a mutex).
class SqliteDatabase {
 public:
  // Opens (creating the file, mode 0600, and its parent directory if
  // needed), sets WAL, synchronous=FULL, secure_delete and a busy timeout, then
  // applies `migrations[i]` for every i >= the stored schema version, each in
  // its own transaction. Fails if the file's schema is newer than `migrations`
  // knows.
  static absl::StatusOr<std::unique_ptr<SqliteDatabase>> Open(
      const std::string& path, const std::vector<std::string>& migrations);

  ~SqliteDatabase();
  SqliteDatabase(const SqliteDatabase&) = delete;
  SqliteDatabase& operator=(const SqliteDatabase&) = delete;

  absl::StatusOr<SqliteStatement> Prepare(absl::string_view sql);
  // Runs one or more statements without results.
  absl::Status Execute(absl::string_view sql);

  // Opens a new connection first if the last write failed for an I/O
  // error or a full disk (a connection stays broken after those); Prepare
  // does the same outside a transaction.
  absl::Status Begin();
  // For owners that saw a statement fail for the engine's reasons (an
  // autocommit write): reopen before the next statement.
  void ReopenBeforeNextUse() { needs_reopen_ = true; }
  absl::Status Commit() { return Execute("COMMIT"); }
  void Rollback();
  // False once SQLite has rolled a transaction back by itself, as it may
  // after a full disk or an I/O error: what ran after that ran outside it.
  bool InTransaction() const;

  const std::string& path() const { return path_; }

  // Copies the write-ahead log into the database and truncates it, so
  // that rows deleted (and, with secure_delete, zeroed) are gone from
  // both files; called after deleting a person's data.
  absl::Status ScrubWriteAheadLog();

  // Fails when the file became unusable: a query errors, or the file at
  // `path` is gone or was replaced (writes would go to a file nobody will
  // ever open again).
  absl::Status CheckHealth();

 private:
  SqliteDatabase(std::string path, sqlite3* db)
      : path_(std::move(path)), db_(db) {}
  absl::Status Migrate(const std::vector<std::string>& migrations);
  // A connection with the pragmas every one of the service's needs.
  static absl::StatusOr<sqlite3*> OpenConnection(const std::string& path);
  // Marks the connection for reopening after an I/O error or a full disk.
  void NoteFailure(int rc);
  // Opens a new connection in place of one marked broken, unless a
  // transaction is open.
  absl::Status ReopenIfBroken();

  std::string path_;
  sqlite3* db_ = nullptr;
  uint64_t inode_ = 0;  // of `path_` when opened
  bool needs_reopen_ = false;
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_SQLITE_DATABASE_H_
