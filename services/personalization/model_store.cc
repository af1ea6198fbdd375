#include "services/personalization/model_store.h"

#include "absl/strings/str_cat.h"
#include "common/audit/audit_log.h"
#include "common/util/status_macros.h"

namespace taaco {

const SqlMigrations& ModelStore::Schema() {
  static const auto* migrations = new SqlMigrations{
      .name = "personalization",
      .sqlite =
          {
              // 1: model versions.
              "CREATE TABLE models ("
              "  user_id TEXT NOT NULL, version INTEGER NOT NULL,"
              "  blob BLOB NOT NULL,"
              "  feedback_count INTEGER NOT NULL, datapoints INTEGER NOT NULL,"
              "  train_loss REAL NOT NULL, train_accuracy REAL NOT NULL,"
              "  trained_unix_ms INTEGER NOT NULL, config TEXT NOT NULL,"
              "  PRIMARY KEY (user_id, version));",
              // 2: what each version was trained from, so that any replica
              // recognises a repeated retrain.
              "ALTER TABLE models"
              "  ADD COLUMN trained_from TEXT NOT NULL DEFAULT '';",
              // 3: the decision journal (DecisionJournal).
              "CREATE TABLE decisions ("
              "  decision_id TEXT PRIMARY KEY, user_id TEXT NOT NULL,"
              "  decided_unix_ms INTEGER NOT NULL, record BLOB NOT NULL);"
              "CREATE INDEX decisions_by_user"
              "  ON decisions (user_id, decided_unix_ms, decision_id);"
              "CREATE INDEX decisions_by_time ON decisions (decided_unix_ms);",
              // 4: the audit log (AuditLog).
              AuditLog::Schema(SqlDialect::kSqlite),
              // 5: the decision journal in groups of a user's decisions
              // (DecisionJournal); the table of one row per decision
              // goes, with its rows.
              "DROP TABLE decisions;"
              "CREATE TABLE decision_groups ("
              "  group_id INTEGER PRIMARY KEY, user_id TEXT NOT NULL,"
              "  first_unix_ms INTEGER NOT NULL, last_unix_ms INTEGER NOT NULL,"
              "  decisions INTEGER NOT NULL, records BLOB NOT NULL);"
              "CREATE INDEX decision_groups_by_user ON decision_groups"
              "  (user_id, last_unix_ms, first_unix_ms, decisions);"
              "CREATE INDEX decision_groups_by_time"
              "  ON decision_groups (last_unix_ms);",
          },
      .postgres =
          {
              "CREATE TABLE models ("
              "  user_id TEXT NOT NULL, version BIGINT NOT NULL,"
              "  blob BYTEA NOT NULL,"
              "  feedback_count BIGINT NOT NULL, datapoints BIGINT NOT NULL,"
              "  train_loss DOUBLE PRECISION NOT NULL,"
              "  train_accuracy DOUBLE PRECISION NOT NULL,"
              "  trained_unix_ms BIGINT NOT NULL, config TEXT NOT NULL,"
              "  PRIMARY KEY (user_id, version));",
              // 2: as SQLite's 2.
              "ALTER TABLE models"
              "  ADD COLUMN trained_from TEXT NOT NULL DEFAULT '';",
              // 3, 4: as SQLite's.
              "CREATE TABLE decisions ("
              "  decision_id TEXT PRIMARY KEY, user_id TEXT NOT NULL,"
              "  decided_unix_ms BIGINT NOT NULL, record BYTEA NOT NULL);"
              "CREATE INDEX decisions_by_user"
              "  ON decisions (user_id, decided_unix_ms, decision_id);"
              "CREATE INDEX decisions_by_time ON decisions (decided_unix_ms);",
              AuditLog::Schema(SqlDialect::kPostgres),
              // 5: as SQLite's.
              "DROP TABLE decisions;"
              "CREATE TABLE decision_groups ("
              "  group_id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,"
              "  user_id TEXT NOT NULL,"
              "  first_unix_ms BIGINT NOT NULL, last_unix_ms BIGINT NOT NULL,"
              "  decisions BIGINT NOT NULL, records BYTEA NOT NULL);"
              "CREATE INDEX decision_groups_by_user ON decision_groups"
              "  (user_id, last_unix_ms, first_unix_ms, decisions);"
              "CREATE INDEX decision_groups_by_time"
              "  ON decision_groups (last_unix_ms);",
          },
  };
  return *migrations;
}

namespace {

// Training leases are advisory locks of this class id (two-key space).
constexpr int64_t kTrainingLeaseClass = 7306;

}  // namespace

absl::StatusOr<std::unique_ptr<ModelStore>> ModelStore::Open(
    const std::string& spec) {
  absl::StatusOr<std::unique_ptr<SqlDatabase>> database =
      OpenSqlDatabase(spec, Schema());
  if (!database.ok()) return database.status();
  return std::unique_ptr<ModelStore>(new ModelStore(std::move(*database)));
}

absl::StatusOr<int64_t> ModelStore::Put(const std::string& user_id,
                                        const ModelRecord& record) {
  absl::MutexLock lock(&mutex_);
  return PutKeeping(user_id, record, kKeptVersions);
}

void ModelStore::set_on_writable(std::function<void(bool)> on_writable) {
  absl::MutexLock lock(&mutex_);
  database_->set_write_listener(std::move(on_writable));
}

absl::StatusOr<int64_t> ModelStore::Replace(const std::string& user_id,
                                            const ModelRecord& record) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(const int64_t version, PutKeeping(user_id, record, 1));
  RETURN_IF_ERROR(database_->ScrubDeletedRows());
  return version;
}

absl::StatusOr<int64_t> ModelStore::PutKeeping(const std::string& user_id,
                                               const ModelRecord& record,
                                               int kept_versions) {
  if (absl::Status s = database_->Begin(); !s.ok()) {
    database_->ReportWrite(s);
    return s;
  }
  // Every failure here is the engine's.
  auto fail = [&](absl::Status status) {
    database_->Rollback();
    database_->ReportWrite(status);
    return status;
  };
  if (database_->dialect() == SqlDialect::kPostgres) {
    // Replicas storing versions of one user take turns for the number.
    absl::StatusOr<SqlStatement> lock = database_->Prepare(
        "SELECT pg_advisory_xact_lock(hashtextextended(?1, 1))");
    if (!lock.ok()) return fail(lock.status());
    if (absl::Status s = lock->Bind(1, user_id).Run(); !s.ok()) return fail(s);
  }
  absl::StatusOr<SqlStatement> next = database_->Prepare(
      "SELECT COALESCE(MAX(version), 0) + 1 FROM models WHERE user_id = ?1");
  if (!next.ok()) return fail(next.status());
  next->Bind(1, user_id);
  if (absl::StatusOr<bool> row = next->Step(); !row.ok())
    return fail(row.status());
  const int64_t version = next->ColumnInt(0);
  absl::StatusOr<SqlStatement> insert = database_->Prepare(
      "INSERT INTO models (user_id, version, blob, feedback_count, datapoints,"
      " train_loss, train_accuracy, trained_unix_ms, config, trained_from)"
      " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)");
  if (!insert.ok()) return fail(insert.status());
  insert->Bind(1, user_id)
      .Bind(2, version)
      .BindBlob(3, record.blob)
      .Bind(4, static_cast<int64_t>(record.meta.feedback_count))
      .Bind(5, static_cast<int64_t>(record.meta.datapoints))
      .Bind(6, record.meta.train_loss)
      .Bind(7, record.meta.train_accuracy)
      .Bind(8, record.meta.trained_unix_ms)
      .Bind(9, record.meta.config)
      .Bind(10, record.meta.trained_from);
  if (absl::Status s = insert->Run(); !s.ok()) return fail(s);
  absl::StatusOr<SqlStatement> prune = database_->Prepare(
      "DELETE FROM models WHERE user_id = ?1 AND version <= ?2");
  if (!prune.ok()) return fail(prune.status());
  prune->Bind(1, user_id).Bind(2, version - kept_versions);
  if (absl::Status s = prune->Run(); !s.ok()) return fail(s);
  if (absl::Status s = database_->Commit(); !s.ok()) return fail(s);
  database_->ReportWrite(absl::OkStatus());
  return version;
}

absl::StatusOr<std::optional<ModelRecord>> ModelStore::Latest(
    const std::string& user_id, int64_t below) {
  return LatestRow(user_id, below, /*with_blob=*/true);
}

absl::StatusOr<std::optional<ModelMeta>> ModelStore::LatestMeta(
    const std::string& user_id) {
  ASSIGN_OR_RETURN(std::optional<ModelRecord> record,
                   LatestRow(user_id, std::numeric_limits<int64_t>::max(),
                             /*with_blob=*/false));
  if (!record.has_value()) return std::nullopt;
  return std::move(record->meta);
}

absl::StatusOr<std::optional<ModelRecord>> ModelStore::LatestRow(
    const std::string& user_id, int64_t below, bool with_blob) {
  absl::MutexLock lock(&mutex_);
  absl::StatusOr<SqlStatement> select = database_->Prepare(absl::StrCat(
      "SELECT version, ", with_blob ? "blob" : "NULL",
      ", feedback_count, datapoints, train_loss, train_accuracy,"
      " trained_unix_ms, config, trained_from FROM models WHERE user_id = ?1"
      " AND version < ?2 ORDER BY version DESC LIMIT 1"));
  if (!select.ok()) return select.status();
  select->Bind(1, user_id).Bind(2, below);
  absl::StatusOr<bool> row = select->Step();
  if (!row.ok()) return row.status();
  if (!*row) return std::nullopt;
  ModelRecord record;
  record.meta.version = select->ColumnInt(0);
  if (with_blob) record.blob = select->ColumnBlob(1);
  record.meta.feedback_count = static_cast<int>(select->ColumnInt(2));
  record.meta.datapoints = static_cast<int>(select->ColumnInt(3));
  record.meta.train_loss = select->ColumnDouble(4);
  record.meta.train_accuracy = select->ColumnDouble(5);
  record.meta.trained_unix_ms = select->ColumnInt(6);
  record.meta.config = select->ColumnText(7);
  record.meta.trained_from = select->ColumnText(8);
  return record;
}

absl::StatusOr<int> ModelStore::DeleteAll(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  {
    absl::StatusOr<SqlStatement> remove = database_->Prepare(
        "DELETE FROM models WHERE user_id = ?1 RETURNING version");
    if (!remove.ok()) return remove.status();
    remove->Bind(1, user_id);
    while (true) {
      absl::StatusOr<bool> row = remove->Step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      ++deleted;
    }
  }
  if (deleted > 0) {
    if (absl::Status s = database_->ScrubDeletedRows(); !s.ok()) return s;
  }
  return deleted;
}

absl::StatusOr<int64_t> ModelStore::LatestVersion(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  absl::StatusOr<SqlStatement> select = database_->Prepare(
      "SELECT COALESCE(MAX(version), 0) FROM models WHERE user_id = ?1");
  if (!select.ok()) return select.status();
  select->Bind(1, user_id);
  absl::StatusOr<bool> row = select->Step();
  if (!row.ok()) return row.status();
  return select->ColumnInt(0);
}

absl::StatusOr<bool> ModelStore::TryTrainingLease(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  if (database_->dialect() != SqlDialect::kPostgres) return true;
  absl::StatusOr<SqlStatement> take = database_->Prepare(
      "SELECT pg_try_advisory_lock(CAST(?1 AS INTEGER), hashtext(?2))");
  if (!take.ok()) return take.status();
  take->Bind(1, kTrainingLeaseClass).Bind(2, user_id);
  absl::StatusOr<bool> row = take->Step();
  if (!row.ok()) return row.status();
  return *row && take->ColumnText(0) == "t";
}

void ModelStore::ReleaseTrainingLease(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  if (database_->dialect() != SqlDialect::kPostgres) return;
  absl::StatusOr<SqlStatement> release = database_->Prepare(
      "SELECT pg_advisory_unlock(CAST(?1 AS INTEGER), hashtext(?2))");
  if (release.ok()) {
    (void)release->Bind(1, kTrainingLeaseClass).Bind(2, user_id).Run();
  }
}

}  // namespace taaco
