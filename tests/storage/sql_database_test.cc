// SqlDatabase on each engine (an SQLite file, a database of a throwaway
// PostgreSQL server), through OpenSqlDatabase as the services open it:
// every column type read back exactly, transactions, migrations (applied
// once, atomic, never downgraded), errors that name no schema, and
// statements run together (RunPipelined).
#include "common/storage/sql_database.h"

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/storage/sql_transaction.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/storage/both_engines.h"

namespace taaco {
namespace {

SqlMigrations Migrations(int count) {
  SqlMigrations migrations{.name = "sql_database_test"};
  const std::vector<std::string> sqlite = {
      "CREATE TABLE items (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE,"
      " weight REAL, payload BLOB)",
      "ALTER TABLE items ADD COLUMN note TEXT DEFAULT ''"};
  const std::vector<std::string> postgres = {
      "CREATE TABLE items (id BIGINT PRIMARY KEY, name TEXT NOT NULL UNIQUE,"
      " weight DOUBLE PRECISION, payload BYTEA)",
      "ALTER TABLE items ADD COLUMN note TEXT DEFAULT ''"};
  migrations.sqlite.assign(sqlite.begin(), sqlite.begin() + count);
  migrations.postgres.assign(postgres.begin(), postgres.begin() + count);
  return migrations;
}

class SqlDatabaseTest : public ::testing::TestWithParam<SqlDialect> {
 protected:
  void SetUp() override {
    absl::StatusOr<std::string> spec =
        testing::StoreSpecFor(GetParam(), directory_.File("service.db"));
    ASSERT_TRUE(spec.ok()) << spec.status();
    spec_ = *spec;
  }
  std::unique_ptr<SqlDatabase> Open(int migrations = 2) {
    absl::StatusOr<std::unique_ptr<SqlDatabase>> db =
        OpenSqlDatabase(spec_, Migrations(migrations));
    EXPECT_TRUE(db.ok()) << db.status();
    if (db.ok()) EXPECT_EQ((*db)->dialect(), GetParam());
    return db.ok() ? *std::move(db) : nullptr;
  }
  int64_t CountItems(SqlDatabase& db) {
    absl::StatusOr<SqlStatement> count =
        db.Prepare("SELECT count(*) FROM items");
    EXPECT_TRUE(count.ok()) << count.status();
    EXPECT_TRUE(count->Step().value_or(false));
    return count->ColumnInt(0);
  }

  // `count` inserts of items from `first_id` on, named `prefix` and the id.
  static std::vector<SqlStatement> Inserts(SqlDatabase& db, int64_t first_id,
                                           int count,
                                           absl::string_view prefix) {
    std::vector<SqlStatement> statements;
    for (int64_t id = first_id; id < first_id + count; ++id) {
      absl::StatusOr<SqlStatement> insert =
          db.Prepare("INSERT INTO items (id, name) VALUES (?1, ?2)");
      EXPECT_TRUE(insert.ok()) << insert.status();
      if (!insert.ok()) break;
      insert->Bind(1, id).Bind(2, absl::StrCat(prefix, id));
      statements.push_back(*std::move(insert));
    }
    return statements;
  }
  static std::vector<SqlStatement*> Pointers(
      std::vector<SqlStatement>& statements) {
    std::vector<SqlStatement*> pointers;
    for (SqlStatement& statement : statements) pointers.push_back(&statement);
    return pointers;
  }

  testing::ScratchDirectory directory_;
  std::string spec_;
};

TAACO_INSTANTIATE_ON_BOTH_ENGINES(SqlDatabaseTest);

TEST_P(SqlDatabaseTest, EveryColumnTypeComesBackExactly) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  const std::string bytes("\0\x01\xff\x00?1'", 7);
  // A bound value holding ?1, quotes and non-ASCII is data, not SQL.
  const std::string name = "it's a \"kettle\" ?1 \xc3\xbc";
  const double weight = 0.1 + 0.2;
  absl::StatusOr<SqlStatement> insert = db->Prepare(
      "INSERT INTO items (id, name, weight, payload) VALUES (?1, ?2, ?3, ?4)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  ASSERT_TRUE(insert->Bind(1, std::numeric_limits<int64_t>::max())
                  .Bind(2, name)
                  .Bind(3, weight)
                  .BindBlob(4, bytes)
                  .Run()
                  .ok());
  insert->Reset();
  ASSERT_TRUE(insert->Bind(1, std::numeric_limits<int64_t>::min())
                  .Bind(2, "")
                  .Bind(3, -1e-300)
                  .BindBlob(4, "")
                  .Run()
                  .ok());
  absl::StatusOr<SqlStatement> select = db->Prepare(
      "SELECT id, name, weight, payload, note FROM items ORDER BY id DESC");
  ASSERT_TRUE(select.ok()) << select.status();
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnInt(0), std::numeric_limits<int64_t>::max());
  EXPECT_EQ(select->ColumnText(1), name);
  EXPECT_EQ(select->ColumnDouble(2), weight);
  EXPECT_EQ(select->ColumnBlob(3), bytes);
  EXPECT_EQ(select->ColumnText(4), "");  // the second migration's column
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnInt(0), std::numeric_limits<int64_t>::min());
  EXPECT_EQ(select->ColumnText(1), "");
  EXPECT_EQ(select->ColumnDouble(2), -1e-300);
  EXPECT_EQ(select->ColumnBlob(3), "");
  EXPECT_FALSE(*select->Step());
}

// A placeholder binds by its number, whether the numbers run in order (as
// in a many-row insert, which SQLite is given as plain "?"), repeat or
// skip back.
TEST_P(SqlDatabaseTest, PlaceholdersBindByTheirNumbersInAnyOrder) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  absl::StatusOr<SqlStatement> insert = db->Prepare(
      "INSERT INTO items (id, name, weight, payload) VALUES"
      " (?1, ?2, ?3, ?4), (?5, ?6, ?7, ?8)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  ASSERT_TRUE(insert->Bind(1, int64_t{1})
                  .Bind(2, "first")
                  .Bind(3, 1.5)
                  .BindBlob(4, "a")
                  .Bind(5, int64_t{2})
                  .Bind(6, "second")
                  .Bind(7, 2.5)
                  .BindBlob(8, "b")
                  .Run()
                  .ok());
  absl::StatusOr<SqlStatement> select = db->Prepare(
      "SELECT name FROM items WHERE id = ?2 OR (id = ?1 AND name = ?3)"
      " ORDER BY id");
  ASSERT_TRUE(select.ok()) << select.status();
  select->Bind(1, int64_t{1}).Bind(2, int64_t{2}).Bind(3, "first");
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnText(0), "first");
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnText(0), "second");
  EXPECT_FALSE(*select->Step());
  absl::StatusOr<SqlStatement> repeated =
      db->Prepare("SELECT COUNT(*) FROM items WHERE id >= ?1 AND id <= ?1");
  ASSERT_TRUE(repeated.ok()) << repeated.status();
  repeated->Bind(1, int64_t{2});
  ASSERT_TRUE(*repeated->Step());
  EXPECT_EQ(repeated->ColumnInt(0), 1);
}

TEST_P(SqlDatabaseTest, RollbackUndoesAndCommitKeeps) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  ASSERT_TRUE(db->Begin().ok());
  EXPECT_TRUE(db->InTransaction());
  ASSERT_TRUE(
      db->Execute("INSERT INTO items (id, name) VALUES (1, 'gone')").ok());
  db->Rollback();
  EXPECT_FALSE(db->InTransaction());
  EXPECT_EQ(CountItems(*db), 0);
  ASSERT_TRUE(db->Begin().ok());
  ASSERT_TRUE(
      db->Execute("INSERT INTO items (id, name) VALUES (2, 'kept')").ok());
  ASSERT_TRUE(db->Commit().ok());
  EXPECT_FALSE(db->InTransaction());
  // Seen by another connection, as another replica would.
  std::unique_ptr<SqlDatabase> other = Open();
  ASSERT_NE(other, nullptr);
  EXPECT_EQ(CountItems(*other), 1);
  EXPECT_TRUE(db->CheckHealth().ok());
}

TEST_P(SqlDatabaseTest, RelaxedCommitsStopWaitingForTheDiskOnThatConnection) {
  std::unique_ptr<SqlDatabase> relaxed = Open();
  std::unique_ptr<SqlDatabase> other = Open();
  ASSERT_NE(relaxed, nullptr);
  ASSERT_NE(other, nullptr);
  ASSERT_TRUE(relaxed->RelaxCommitDurability().ok());
  auto setting = [](SqlDatabase& db, const char* query) {
    absl::StatusOr<SqlStatement> statement = db.Prepare(query);
    EXPECT_TRUE(statement.ok()) << statement.status();
    if (!statement.ok() || !statement->Step().value_or(false))
      return std::string();
    return statement->ColumnText(0);
  };
  if (GetParam() == SqlDialect::kSqlite) {
    // NORMAL is 1, FULL 2; the log is checkpointed past 10,000 pages.
    EXPECT_EQ(setting(*relaxed, "PRAGMA synchronous"), "1");
    EXPECT_EQ(setting(*relaxed, "PRAGMA wal_autocheckpoint"), "10000");
    EXPECT_EQ(setting(*other, "PRAGMA synchronous"), "2");
    EXPECT_EQ(setting(*other, "PRAGMA wal_autocheckpoint"), "1000");
  } else {
    EXPECT_EQ(setting(*relaxed, "SHOW synchronous_commit"), "off");
    EXPECT_EQ(setting(*other, "SHOW synchronous_commit"), "on");
  }
  // Still atomic and seen by the other connection.
  ASSERT_TRUE(relaxed->Begin().ok());
  ASSERT_TRUE(
      relaxed->Execute("INSERT INTO items (id, name) VALUES (1, 'kept')").ok());
  ASSERT_TRUE(relaxed->Commit().ok());
  EXPECT_EQ(CountItems(*other), 1);
}

TEST_P(SqlDatabaseTest, ATransactionLeftUncommittedRollsBack) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  {
    absl::StatusOr<SqlTransaction> transaction = SqlTransaction::Begin(*db);
    ASSERT_TRUE(transaction.ok()) << transaction.status();
    ASSERT_TRUE(
        db->Execute("INSERT INTO items (id, name) VALUES (1, 'gone')").ok());
  }  // an early return, say
  EXPECT_FALSE(db->InTransaction());
  EXPECT_EQ(CountItems(*db), 0);
  {
    absl::StatusOr<SqlTransaction> transaction = SqlTransaction::Begin(*db);
    ASSERT_TRUE(transaction.ok());
    ASSERT_TRUE(
        db->Execute("INSERT INTO items (id, name) VALUES (2, 'kept')").ok());
    ASSERT_TRUE(transaction->Commit().ok());
  }
  EXPECT_FALSE(db->InTransaction());
  EXPECT_EQ(CountItems(*db), 1);
  {
    // A statement fails (a duplicate name): the guard rolls back, and the
    // connection is usable after.
    absl::StatusOr<SqlTransaction> transaction = SqlTransaction::Begin(*db);
    ASSERT_TRUE(transaction.ok());
    EXPECT_FALSE(
        db->Execute("INSERT INTO items (id, name) VALUES (3, 'kept')").ok());
  }
  EXPECT_FALSE(db->InTransaction());
  EXPECT_EQ(CountItems(*db), 1);
}

TEST_P(SqlDatabaseTest, NamedLocksExcludeOtherConnectionsWhereTheyShare) {
  std::unique_ptr<SqlDatabase> first = Open();
  std::unique_ptr<SqlDatabase> second = Open();
  ASSERT_NE(first, nullptr);
  ASSERT_NE(second, nullptr);
  absl::StatusOr<bool> taken = first->TryLock(LockSpace::kTrainingLease, "u1");
  ASSERT_TRUE(taken.ok()) << taken.status();
  EXPECT_TRUE(*taken);
  // Another key, another space: free.
  EXPECT_TRUE(*second->TryLock(LockSpace::kTrainingLease, "u2"));
  EXPECT_TRUE(*second->TryLock(LockSpace::kRetrainClaim, "u1"));
  // The same key and space from another connection: held where processes
  // share the database; an SQLite file has one writing process.
  EXPECT_EQ(*second->TryLock(LockSpace::kTrainingLease, "u1"),
            !first->shared());
  ASSERT_TRUE(first->Unlock(LockSpace::kTrainingLease, "u1").ok());
  if (first->shared()) {
    EXPECT_TRUE(*second->TryLock(LockSpace::kTrainingLease, "u1"));
  }
  // Until commit: released when the transaction ends.
  ASSERT_TRUE(first->Begin().ok());
  ASSERT_TRUE(first->LockUntilCommit(LockSpace::kUserFeedback, "u1").ok());
  absl::StatusOr<std::optional<SqlStatement>> pipelined =
      second->PrepareLockUntilCommit(LockSpace::kUserFeedback, "u1");
  ASSERT_TRUE(pipelined.ok()) << pipelined.status();
  EXPECT_EQ(pipelined->has_value(), first->shared());
  ASSERT_TRUE(first->Commit().ok());
  if (pipelined->has_value()) {
    ASSERT_TRUE(second->Begin().ok());
    EXPECT_TRUE((*pipelined)->Run().ok());  // would wait were it held
    ASSERT_TRUE(second->Commit().ok());
  }
}

TEST_P(SqlDatabaseTest, AConstraintViolationIsAnErrorThatNamesNoSchema) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  absl::StatusOr<SqlStatement> insert =
      db->Prepare("INSERT INTO items (id, name) VALUES (?1, ?2)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  ASSERT_TRUE(insert->Bind(1, int64_t{1}).Bind(2, "same").Run().ok());
  insert->Reset();
  const absl::Status again = insert->Bind(1, int64_t{2}).Bind(2, "same").Run();
  EXPECT_FALSE(again.ok());
  EXPECT_FALSE(absl::StrContains(again.message(), "items")) << again;
  EXPECT_FALSE(absl::StrContains(again.message(), "INSERT")) << again;
  // The connection stays usable.
  EXPECT_EQ(CountItems(*db), 1);
}

TEST_P(SqlDatabaseTest, MigrationsRunOnceAndNeverDowngrade) {
  {
    std::unique_ptr<SqlDatabase> first = Open(1);
    ASSERT_NE(first, nullptr);
    ASSERT_TRUE(
        first->Execute("INSERT INTO items (id, name) VALUES (1, 'x')").ok());
  }
  {
    // Re-opening applies only the new migration; the row survives.
    std::unique_ptr<SqlDatabase> second = Open(2);
    ASSERT_NE(second, nullptr);
    EXPECT_EQ(CountItems(*second), 1);
  }
  absl::StatusOr<std::unique_ptr<SqlDatabase>> older =
      OpenSqlDatabase(spec_, Migrations(1));
  EXPECT_EQ(older.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_P(SqlDatabaseTest, AFailingMigrationLeavesTheSchemaAsItWas) {
  SqlMigrations broken = Migrations(1);
  broken.sqlite.push_back(
      "CREATE TABLE extra (x INTEGER); SELECT * FROM missing");
  broken.postgres.push_back(
      "CREATE TABLE extra (x INTEGER); SELECT * FROM missing");
  EXPECT_FALSE(OpenSqlDatabase(spec_, broken).ok());
  std::unique_ptr<SqlDatabase> db = Open(1);
  ASSERT_NE(db, nullptr);
  absl::StatusOr<SqlStatement> extra = db->Prepare("SELECT * FROM extra");
  // Rolled back with its version (PostgreSQL may report it at the first
  // step rather than at preparation).
  EXPECT_TRUE(!extra.ok() || !extra->Step().ok());
  db.reset();
  EXPECT_NE(Open(2), nullptr);
}

TEST_P(SqlDatabaseTest, PipelinedStatementsRunInOrderAndStopAtTheFirstFailure) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  ASSERT_TRUE(db->Begin().ok());
  absl::StatusOr<SqlStatement> insert = db->Prepare(
      "INSERT INTO items (id, name, payload) VALUES (?1, ?2, ?3) RETURNING id");
  absl::StatusOr<SqlStatement> count =
      db->Prepare("SELECT count(*) FROM items");
  absl::StatusOr<SqlStatement> duplicate =
      db->Prepare("INSERT INTO items (id, name) VALUES (?1, ?2)");
  absl::StatusOr<SqlStatement> after =
      db->Prepare("INSERT INTO items (id, name) VALUES (?1, ?2)");
  ASSERT_TRUE(insert.ok() && count.ok() && duplicate.ok() && after.ok());
  insert->Bind(1, int64_t{7})
      .Bind(2, "first")
      .BindBlob(3, std::string(3, '\0'));
  duplicate->Bind(1, int64_t{8}).Bind(2, "first");
  after->Bind(1, int64_t{9}).Bind(2, "never");
  // Each sees what the ones before it wrote.
  std::vector<SqlStatement*> ok_part = {&*insert, &*count};
  ASSERT_TRUE(db->RunPipelined(ok_part).ok());
  ASSERT_TRUE(insert->Step().value_or(false));
  EXPECT_EQ(insert->ColumnInt(0), 7);
  EXPECT_FALSE(insert->Step().value_or(true));
  ASSERT_TRUE(count->Step().value_or(false));
  EXPECT_EQ(count->ColumnInt(0), 1);

  count->Reset();
  std::vector<SqlStatement*> failing = {&*count, &*duplicate, &*after};
  const absl::Status status = db->RunPipelined(failing);
  EXPECT_FALSE(status.ok());
  EXPECT_FALSE(absl::StrContains(status.message(), "items")) << status;
  ASSERT_TRUE(count->Step().value_or(false));  // ran before the failure
  EXPECT_EQ(count->ColumnInt(0), 1);
  db->Rollback();
  // The connection is usable again, and nothing of the transaction stayed.
  EXPECT_EQ(CountItems(*db), 0);
  EXPECT_TRUE(db->CheckHealth().ok());
}

TEST_P(SqlDatabaseTest, ALongPipelineOfLargeValuesCompletes) {
  // More than the socket buffers hold in both directions: the sender must
  // read answers while it writes.
  constexpr int kRows = 400;
  const std::string payload(64 * 1024, 'p');
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  ASSERT_TRUE(db->Begin().ok());
  std::vector<SqlStatement> statements;
  statements.reserve(kRows);
  for (int i = 0; i < kRows; ++i) {
    absl::StatusOr<SqlStatement> insert = db->Prepare(
        "INSERT INTO items (id, name, payload) VALUES (?1, ?2, ?3)"
        " RETURNING payload");
    ASSERT_TRUE(insert.ok()) << insert.status();
    insert->Bind(1, int64_t{i})
        .Bind(2, absl::StrCat("item ", i))
        .BindBlob(3, payload);
    statements.push_back(*std::move(insert));
  }
  ASSERT_TRUE(db->RunPipelined(Pointers(statements)).ok());
  for (SqlStatement& statement : statements) {
    ASSERT_TRUE(statement.Step().value_or(false));
    ASSERT_EQ(statement.ColumnBlob(0), payload);
    ASSERT_TRUE(statement.Run().ok());  // finished: SQLite may commit
  }
  ASSERT_TRUE(db->Commit().ok());
  EXPECT_EQ(CountItems(*db), kRows);
}

// Only PostgreSQL keeps statements prepared on the server.
class PostgresSqlDatabaseTest : public SqlDatabaseTest {};
TAACO_INSTANTIATE_ON_POSTGRES(PostgresSqlDatabaseTest);

TEST_P(PostgresSqlDatabaseTest, AStatementTheServerForgotIsPreparedAgain) {
  std::unique_ptr<SqlDatabase> db = Open();
  ASSERT_NE(db, nullptr);
  EXPECT_EQ(CountItems(*db), 0);  // prepared on first use
  EXPECT_EQ(CountItems(*db), 0);
  // As a connection pooler switching server connections would.
  ASSERT_TRUE(db->Execute("DEALLOCATE ALL").ok());
  absl::StatusOr<SqlStatement> count =
      db->Prepare("SELECT count(*) FROM items");
  ASSERT_TRUE(count.ok());
  EXPECT_FALSE(count->Step().ok());  // the one call that met it
  EXPECT_EQ(CountItems(*db), 0);
}

TEST_P(PostgresSqlDatabaseTest,
       APipelineOnALostConnectionFailsAndTheNextWorks) {
  std::unique_ptr<SqlDatabase> db = Open();
  std::unique_ptr<SqlDatabase> admin = Open();
  ASSERT_NE(db, nullptr);
  ASSERT_NE(admin, nullptr);
  ASSERT_TRUE(db->Begin().ok());
  // Prepared on this connection, so that the pipeline itself meets the loss.
  absl::StatusOr<SqlStatement> first =
      db->Prepare("INSERT INTO items (id, name) VALUES (?1, ?2)");
  ASSERT_TRUE(first.ok());
  ASSERT_TRUE(first->Bind(1, int64_t{100}).Bind(2, "before").Run().ok());
  // The server drops the connection in the middle of the transaction, as a
  // failover or an administrator would.
  ASSERT_TRUE(admin
                  ->Execute("SELECT pg_terminate_backend(pid) FROM "
                            "pg_stat_activity WHERE datname = "
                            "current_database() AND pid <> pg_backend_pid()")
                  .ok());
  std::vector<SqlStatement> lost_inserts = Inserts(*db, 0, 3, "lost ");
  const absl::Status lost = db->RunPipelined(Pointers(lost_inserts));
  EXPECT_EQ(lost.code(), absl::StatusCode::kUnavailable) << lost;
  db->Rollback();
  // The next transaction reconnects; nothing of the lost one was stored.
  ASSERT_TRUE(db->Begin().ok());
  std::vector<SqlStatement> kept_inserts = Inserts(*db, 10, 2, "kept ");
  ASSERT_TRUE(db->RunPipelined(Pointers(kept_inserts)).ok());
  ASSERT_TRUE(db->Commit().ok());
  EXPECT_EQ(CountItems(*db), 2);
}

}  // namespace
}  // namespace taaco
