// The SQLite wrappers on real files: creation mode, migrations (applied
// once, atomic, never downgraded), statements, transactions, error codes
// and health.
#include "common/storage/sqlite_database.h"

#include <sys/resource.h>
#include <sys/stat.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <string>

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
