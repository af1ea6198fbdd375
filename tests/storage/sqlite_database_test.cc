// The SQLite wrappers on real files: creation mode, migrations (applied
// once, atomic, never downgraded), statements, transactions, error codes,
// health, and connections that keep each other's locks.
#include "common/storage/sqlite_database.h"

#include <spawn.h>
#include <sqlite3.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

const std::vector<std::string> kMigrations = {
    "CREATE TABLE items (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE,"
    " weight REAL, payload BLOB)",
    "ALTER TABLE items ADD COLUMN note TEXT DEFAULT ''"};

int64_t CountItems(SqliteDatabase& db) {
  auto count = db.Prepare("SELECT count(*) FROM items");
  EXPECT_TRUE(count.ok()) << count.status();
  EXPECT_TRUE(*count->Step());
  return count->ColumnInt(0);
}

TEST(SqliteDatabaseTest, CreatesAPrivateFileAndItsFolder) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("nested/dir/service.db");
  auto db = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(db.ok()) << db.status();
  struct stat file_status;
  ASSERT_EQ(::stat(path.c_str(), &file_status), 0);
  EXPECT_EQ(file_status.st_mode & 0777, 0600);
}

// When this binary is started as the other process of the test below
// (TAACO_TEST_OPEN_AND_CLOSE names a database), it does what a backup or an
// operator's tool does, opens the database, counts its items and closes
// it, and exits with the count before any test runs. SQLite checkpoints on
// that close and, if no other process holds a lock on the file, deletes
// its write-ahead log.
const bool kRunAsAnotherProcess = [] {
  const char* path = std::getenv("TAACO_TEST_OPEN_AND_CLOSE");
  if (path == nullptr) return false;
  sqlite3* db = nullptr;
  sqlite3_stmt* count = nullptr;
  int items = -1;
  if (sqlite3_open(path, &db) == SQLITE_OK &&
      sqlite3_prepare_v2(db, "SELECT count(*) FROM items", -1, &count,
                         nullptr) == SQLITE_OK &&
      sqlite3_step(count) == SQLITE_ROW) {
    items = sqlite3_column_int(count, 0);
  }
  sqlite3_finalize(count);
  if (sqlite3_close(db) != SQLITE_OK) items = -1;
  std::_Exit(items >= 0 && items < 100 ? items : 100);
}();

// How many items another process reads in `db` (100 for an error).
int CountItemsInAnotherProcess(const std::string& db) {
  std::vector<char*> argv = {const_cast<char*>("/proc/self/exe"), nullptr};
  const std::string env = "TAACO_TEST_OPEN_AND_CLOSE=" + db;
  std::vector<char*> envp = {const_cast<char*>(env.c_str()), nullptr};
  pid_t child = 0;
  if (posix_spawn(&child, "/proc/self/exe", nullptr, nullptr, argv.data(),
                  envp.data()) != 0) {
    return 100;
  }
  int status = 0;
  if (waitpid(child, &status, 0) != child || !WIFEXITED(status)) return 100;
  return WEXITSTATUS(status);
}

// Closing any descriptor of a file drops every POSIX lock this process
// holds on it. Opening a second connection must not do that to the first:
// another process would find the file unused and delete its write-ahead
// log, and the first connection's later commits would go to a log no
// one reads.
TEST(SqliteDatabaseTest, ASecondConnectionLeavesTheFirstsCommitsDurable) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("service.db");
  auto first = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE((*first)->Execute("INSERT INTO items (name) VALUES ('a')").ok());
  auto second = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(CountItemsInAnotherProcess(path), 1);
  EXPECT_TRUE(std::filesystem::exists(path + "-wal"));
  ASSERT_TRUE((*first)->Execute("INSERT INTO items (name) VALUES ('b')").ok());
  // What the first committed is what anyone reads, while it is open.
  EXPECT_EQ(CountItemsInAnotherProcess(path), 2);
}

TEST(SqliteDatabaseTest, BindsStepsAndReadsEveryColumnType) {
  testing::ScratchDirectory directory;
  auto db = SqliteDatabase::Open(directory.File("a.db"), kMigrations);
  ASSERT_TRUE(db.ok()) << db.status();
  const std::string bytes("\0\x01\xff", 3);
  auto insert = (*db)->Prepare(
      "INSERT INTO items (name, weight, payload) VALUES (?, ?, ?)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  ASSERT_TRUE(
      insert->Bind(1, "kettle").Bind(2, 1.5).BindBlob(3, bytes).Run().ok());
  insert->Reset();
  ASSERT_TRUE(insert->Bind(1, "cup").Bind(2, 0.25).BindBlob(3, "").Run().ok());
  auto select = (*db)->Prepare(
      "SELECT id, name, weight, payload, note FROM items ORDER BY id");
  ASSERT_TRUE(select.ok());
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnInt(0), 1);
  EXPECT_EQ(select->ColumnText(1), "kettle");
  EXPECT_EQ(select->ColumnDouble(2), 1.5);
  EXPECT_EQ(select->ColumnBlob(3), bytes);
  EXPECT_EQ(select->ColumnText(4), "");  // the second migration's column
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnText(1), "cup");
  EXPECT_FALSE(*select->Step());
}

TEST(SqliteDatabaseTest, AConstraintViolationIsAnErrorThatNamesNoSchema) {
  testing::ScratchDirectory directory;
  auto db = SqliteDatabase::Open(directory.File("a.db"), kMigrations);
  ASSERT_TRUE(db.ok());
  auto insert = (*db)->Prepare("INSERT INTO items (name) VALUES (?)");
  ASSERT_TRUE(insert->Bind(1, "same").Run().ok());
  insert->Reset();
  const absl::Status again = insert->Bind(1, "same").Run();
  EXPECT_FALSE(again.ok());
  EXPECT_FALSE(absl::StrContains(again.message(), "items")) << again;
  EXPECT_FALSE(absl::StrContains(again.message(), "INSERT")) << again;
}

TEST(SqliteDatabaseTest, RollbackUndoesAndCommitKeeps) {
  testing::ScratchDirectory directory;
  auto db = SqliteDatabase::Open(directory.File("a.db"), kMigrations);
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE((*db)->Begin().ok());
  EXPECT_TRUE((*db)->InTransaction());
  ASSERT_TRUE((*db)->Execute("INSERT INTO items (name) VALUES ('gone')").ok());
  (*db)->Rollback();
  EXPECT_FALSE((*db)->InTransaction());
  EXPECT_EQ(CountItems(**db), 0);
  ASSERT_TRUE((*db)->Begin().ok());
  ASSERT_TRUE((*db)->Execute("INSERT INTO items (name) VALUES ('kept')").ok());
  ASSERT_TRUE((*db)->Commit().ok());
  EXPECT_EQ(CountItems(**db), 1);
}

// A full disk breaks a connection for good (its writes keep failing after
// the disk has room again); the next transaction starts on a new one.
TEST(SqliteDatabaseTest, WritesWorkAgainOnceAFullDiskHasRoom) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  auto db = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE((*db)->Begin().ok());
  ASSERT_TRUE((*db)->Execute("INSERT INTO items (name) VALUES ('a')").ok());
  ASSERT_TRUE((*db)->Commit().ok());
  uintmax_t largest = 0;
  for (const char* suffix : {"", "-wal", "-shm"}) {
    largest = std::max(largest, std::filesystem::file_size(path + suffix));
  }
  // As good as a full disk: no file may grow. Only the soft limit, so that
  // it can be raised again.
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit unlimited{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &unlimited), 0);
  rlimit full = unlimited;
  full.rlim_cur = static_cast<rlim_t>(largest);
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &full), 0);
  ASSERT_TRUE((*db)->Begin().ok());
  const absl::Status big = (*db)->Execute(
      "INSERT INTO items (name, payload) VALUES ('b', randomblob(200000))");
  absl::Status committed = big.ok() ? (*db)->Commit() : big;
  EXPECT_EQ(committed.code(), absl::StatusCode::kUnavailable) << committed;
  (*db)->Rollback();
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &unlimited), 0);
  std::signal(SIGXFSZ, SIG_DFL);

  ASSERT_TRUE((*db)->Begin().ok());
  ASSERT_TRUE((*db)->Execute("INSERT INTO items (name) VALUES ('c')").ok());
  committed = (*db)->Commit();
  EXPECT_TRUE(committed.ok()) << committed;
  EXPECT_EQ(CountItems(**db), 2);
}

TEST(SqliteDatabaseTest, MigrationsRunOnceAndNeverDowngrade) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  {
    auto first = SqliteDatabase::Open(path, {kMigrations[0]});
    ASSERT_TRUE(first.ok()) << first.status();
    ASSERT_TRUE(
        (*first)->Execute("INSERT INTO items (name) VALUES ('x')").ok());
  }
  {
    // Re-opening applies only the new migration; the row survives.
    auto second = SqliteDatabase::Open(path, kMigrations);
    ASSERT_TRUE(second.ok()) << second.status();
    EXPECT_EQ(CountItems(**second), 1);
  }
  auto older = SqliteDatabase::Open(path, {kMigrations[0]});
  EXPECT_EQ(older.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(SqliteDatabaseTest, AFailingMigrationLeavesTheSchemaAsItWas) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  auto broken = SqliteDatabase::Open(
      path, {kMigrations[0], "CREATE TABLE extra (x); SELECT * FROM missing"});
  EXPECT_FALSE(broken.ok());
  auto db = SqliteDatabase::Open(path, {kMigrations[0]});
  ASSERT_TRUE(db.ok()) << db.status();
  auto extra = (*db)->Prepare("SELECT * FROM extra");
  EXPECT_FALSE(extra.ok());  // rolled back with its version
  auto fixed = SqliteDatabase::Open(path, kMigrations);
  EXPECT_TRUE(fixed.ok()) << fixed.status();
}

TEST(SqliteDatabaseTest, HealthFailsOnceTheFileIsGoneOrReplaced) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  auto db = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(db.ok());
  EXPECT_TRUE((*db)->CheckHealth().ok());
  std::filesystem::rename(path, path + ".moved");
  EXPECT_EQ((*db)->CheckHealth().code(), absl::StatusCode::kUnavailable);
  std::ofstream(path) << "";
  EXPECT_EQ((*db)->CheckHealth().code(), absl::StatusCode::kUnavailable);
}

TEST(SqliteDatabaseTest, ACorruptFileIsRefused) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  std::ofstream(path) << std::string(8192, 'x');
  auto db = SqliteDatabase::Open(path, kMigrations);
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), absl::StatusCode::kDataLoss) << db.status();
}

TEST(SqliteDatabaseTest, ScrubbingTheLogEmptiesIt) {
  testing::ScratchDirectory directory;
  const std::string path = directory.File("a.db");
  auto db = SqliteDatabase::Open(path, kMigrations);
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE(
      (*db)->Execute("INSERT INTO items (name) VALUES ('private')").ok());
  ASSERT_TRUE((*db)->Execute("DELETE FROM items").ok());
  ASSERT_TRUE((*db)->ScrubWriteAheadLog().ok());
  EXPECT_EQ(std::filesystem::file_size(path + "-wal"), 0u);
}

}  // namespace
}  // namespace taaco
