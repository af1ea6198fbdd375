#include "common/storage/sqlite_database.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/storage/sqlite_error.h"
#include "common/util/structured_log.h"

namespace taaco {

absl::StatusOr<sqlite3*> SqliteDatabase::OpenConnection(
    const std::string& path) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(
      path.c_str(), &db,
      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
      nullptr);
  if (rc != SQLITE_OK) {
    const std::string message =
        db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close(db);
    return absl::UnavailableError(
        absl::StrCat("cannot open ", path, ": ", message));
  }
  sqlite3_busy_timeout(db, 5000);
  // WAL: readers never block the writer; FULL: an acknowledged commit
  // survives power loss, which feedback acknowledgement relies on;
  // secure_delete: a deleted person's rows are overwritten, not left in
  // free pages.
  constexpr char kPragmas[] =
      "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL; "
      "PRAGMA foreign_keys=ON; PRAGMA secure_delete=ON;";
  if (const int pragma_rc =
          sqlite3_exec(db, kPragmas, nullptr, nullptr, nullptr);
      pragma_rc != SQLITE_OK) {
    const absl::Status status = SqliteError(db, pragma_rc, kPragmas);
    sqlite3_close(db);
    return status;
  }
  return db;
}

absl::StatusOr<std::unique_ptr<SqliteDatabase>> SqliteDatabase::Open(
    const std::string& path, const std::vector<std::string>& migrations) {
  const std::filesystem::path parent =
      std::filesystem::path(path).parent_path();
  if (!parent.empty()) {
    std::error_code error;
    std::filesystem::create_directories(parent, error);
    if (error) {
      return absl::UnavailableError(absl::StrCat(
          "cannot create ", parent.string(), ": ", error.message()));
    }
  }
  // What the files hold is about people: only the service's own account may
  // read them. SQLite gives its -wal and -shm files the database file's
  // mode, so the file is created 0600 before SQLite opens it, and a file
  // left readable by an older deployment is narrowed. By path, never
  // through a descriptor of an existing file: closing any descriptor of a
  // file drops every POSIX lock this process holds on it, and with them
  // the locks of SQLite connections already open here (another process
  // could then take the file for unused and delete its write-ahead log,
  // commits and all).
  struct stat existing;
  if (::stat(path.c_str(), &existing) != 0) {
    // A new file: no connection of this process can hold a lock on it.
    const int fd =
        ::open(path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd >= 0) {
      ::close(fd);
    } else if (errno != EEXIST) {
      return absl::UnavailableError(
          absl::StrCat("cannot open ", path, ": ", std::strerror(errno)));
    }
  }
  if (::chmod(path.c_str(), 0600) != 0) {
    return absl::UnavailableError(absl::StrCat(
        "cannot restrict ", path, " to mode 0600: ", std::strerror(errno)));
  }
  absl::StatusOr<sqlite3*> db = OpenConnection(path);
  if (!db.ok()) return db.status();
  std::unique_ptr<SqliteDatabase> database(new SqliteDatabase(path, *db));
  struct stat file_status;
  if (::stat(path.c_str(), &file_status) == 0)
    database->inode_ = file_status.st_ino;
  if (absl::Status status = database->Migrate(migrations); !status.ok()) {
    return status;
  }
  return database;
}

SqliteDatabase::~SqliteDatabase() { sqlite3_close_v2(db_); }

absl::StatusOr<SqliteStatement> SqliteDatabase::Prepare(absl::string_view sql) {
  if (absl::Status reopened = ReopenIfBroken(); !reopened.ok()) {
    return reopened;
  }
  sqlite3_stmt* statement = nullptr;
  const int rc = sqlite3_prepare_v2(
      db_, sql.data(), static_cast<int>(sql.size()), &statement, nullptr);
  if (rc != SQLITE_OK) return SqliteError(db_, rc, sql);
  return SqliteStatement(db_, statement);
}

absl::Status SqliteDatabase::Execute(absl::string_view sql) {
  const std::string owned(sql);
  const int rc = sqlite3_exec(db_, owned.c_str(), nullptr, nullptr, nullptr);
  if (rc != SQLITE_OK) {
    NoteFailure(rc);
    return SqliteError(db_, rc, sql);
  }
  return absl::OkStatus();
}

absl::Status SqliteDatabase::ScrubWriteAheadLog() {
  int log_frames = 0;
  int checkpointed = 0;
  // Another connection's automatic checkpoint (after any commit that grew
  // the log) makes this one fail at once with SQLITE_BUSY, without waiting
  // in the busy handler; that one ends within milliseconds.
  int rc = SQLITE_BUSY;
  for (int attempt = 0; attempt < 50 && rc == SQLITE_BUSY; ++attempt) {
    if (attempt > 0) absl::SleepFor(absl::Milliseconds(20));
    rc = sqlite3_wal_checkpoint_v2(db_, nullptr, SQLITE_CHECKPOINT_TRUNCATE,
                                   &log_frames, &checkpointed);
  }
  if (rc != SQLITE_OK) return SqliteError(db_, rc, "PRAGMA wal_checkpoint");
  return absl::OkStatus();
}

void SqliteDatabase::Rollback() {
  // The rollback follows the call that failed: its error is the latest.
  NoteFailure(sqlite3_errcode(db_));
  sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
}

void SqliteDatabase::NoteFailure(int rc) {
  // After an I/O error or a full disk a connection keeps failing every
  // write, even once the disk has room again; a new one does not.
  const int primary = rc & 0xff;
  if (primary == SQLITE_IOERR || primary == SQLITE_FULL) needs_reopen_ = true;
}

absl::Status SqliteDatabase::ReopenIfBroken() {
  // Only between transactions: one that is open belongs to its owner.
  if (!needs_reopen_ || InTransaction()) return absl::OkStatus();
  absl::StatusOr<sqlite3*> db = OpenConnection(path_);
  if (!db.ok()) return db.status();
  // Statements still open on the old connection keep it until they are
  // finalized.
  sqlite3_close_v2(db_);
  db_ = *db;
  needs_reopen_ = false;
  Log(LogLevel::kInfo, "sqlite_reopened", {});
  return absl::OkStatus();
}

absl::Status SqliteDatabase::Begin() {
  if (absl::Status reopened = ReopenIfBroken(); !reopened.ok()) {
    return reopened;
  }
  return Execute("BEGIN IMMEDIATE");
}

bool SqliteDatabase::InTransaction() const {
  return sqlite3_get_autocommit(db_) == 0;
}

absl::Status SqliteDatabase::CheckHealth() {
  struct stat file_status;
  if (::stat(path_.c_str(), &file_status) != 0) {
    return absl::UnavailableError(absl::StrCat(path_, " is gone"));
  }
  if (inode_ != 0 && file_status.st_ino != inode_) {
    return absl::UnavailableError(absl::StrCat(path_, " was replaced"));
  }
  absl::StatusOr<SqliteStatement> statement =
      Prepare("SELECT count(*) FROM sqlite_master");
  if (!statement.ok())
    return absl::UnavailableError(statement.status().message());
  absl::StatusOr<bool> row = statement->Step();
  if (!row.ok()) return absl::UnavailableError(row.status().message());
  return absl::OkStatus();
}

absl::Status SqliteDatabase::Migrate(
    const std::vector<std::string>& migrations) {
  if (absl::Status status = Execute("CREATE TABLE IF NOT EXISTS schema_version "
                                    "(version INTEGER NOT NULL)");
      !status.ok()) {
    return status;
  }
  absl::StatusOr<SqliteStatement> read =
      Prepare("SELECT COALESCE(MAX(version), 0) FROM schema_version");
  if (!read.ok()) return read.status();
  absl::StatusOr<bool> row = read->Step();
  if (!row.ok()) return row.status();
  const int stored = static_cast<int>(read->ColumnInt(0));
  // A statement left open would hold a read of the schema, which a
  // migration that drops a table must not find.
  read->Reset();
  if (stored > static_cast<int>(migrations.size())) {
    return absl::FailedPreconditionError(absl::StrCat(
        path_, " has schema version ", stored, ", newer than this binary's ",
        migrations.size(), "; refusing to downgrade"));
  }
  for (int version = stored; version < static_cast<int>(migrations.size());
       ++version) {
    if (absl::Status status = Begin(); !status.ok()) return status;
    absl::Status status = Execute(migrations[version]);
    if (status.ok()) {
      status =
          Execute(absl::StrCat("DELETE FROM schema_version; INSERT INTO "
                               "schema_version VALUES (",
                               version + 1, ")"));
    }
    if (!status.ok()) {
      Rollback();
      return status;
    }
    if (absl::Status commit = Commit(); !commit.ok()) return commit;
  }
  return absl::OkStatus();
}

}  // namespace taaco
