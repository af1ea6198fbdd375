#include "services/personalization/model_store.h"

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/audit/audit_log.h"
#include "common/storage/sql_transaction.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"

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
              // 6: promotion (PromotionCheck): each version's check, and
              // which version serves each user (the newest until now).
              "ALTER TABLE models"
              "  ADD COLUMN promoted INTEGER NOT NULL DEFAULT 1;"
              "ALTER TABLE models"
              "  ADD COLUMN rejection_reason TEXT NOT NULL DEFAULT '';"
              "ALTER TABLE models"
              "  ADD COLUMN replay_points INTEGER NOT NULL DEFAULT 0;"
              "ALTER TABLE models"
              "  ADD COLUMN replay_correct INTEGER NOT NULL DEFAULT 0;"
              "ALTER TABLE models"
              "  ADD COLUMN replay_prohibited INTEGER NOT NULL DEFAULT 0;"
              "ALTER TABLE models"
              "  ADD COLUMN new_prohibited INTEGER NOT NULL DEFAULT 0;"
              "ALTER TABLE models ADD COLUMN baseline TEXT NOT NULL DEFAULT '';"
              "ALTER TABLE models"
              "  ADD COLUMN baseline_correct INTEGER NOT NULL DEFAULT 0;"
              "ALTER TABLE models"
              "  ADD COLUMN baseline_prohibited INTEGER NOT NULL DEFAULT 0;"
              "CREATE TABLE model_serving ("
              "  user_id TEXT PRIMARY KEY, version INTEGER NOT NULL,"
              "  pinned INTEGER NOT NULL, since_unix_ms INTEGER NOT NULL);"
              "INSERT INTO model_serving (user_id, version, pinned,"
              "  since_unix_ms) SELECT user_id, MAX(version), 0, 0"
              "  FROM models GROUP BY user_id;",
              // 7: who a population prior was trained from, as salted
              // digests (PopulationPrior's guard).
              "ALTER TABLE models"
              "  ADD COLUMN contributors TEXT NOT NULL DEFAULT '';",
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
              // 6: as SQLite's.
              "ALTER TABLE models"
              "  ADD COLUMN promoted BIGINT NOT NULL DEFAULT 1,"
              "  ADD COLUMN rejection_reason TEXT NOT NULL DEFAULT '',"
              "  ADD COLUMN replay_points BIGINT NOT NULL DEFAULT 0,"
              "  ADD COLUMN replay_correct BIGINT NOT NULL DEFAULT 0,"
              "  ADD COLUMN replay_prohibited BIGINT NOT NULL DEFAULT 0,"
              "  ADD COLUMN new_prohibited BIGINT NOT NULL DEFAULT 0,"
              "  ADD COLUMN baseline TEXT NOT NULL DEFAULT '',"
              "  ADD COLUMN baseline_correct BIGINT NOT NULL DEFAULT 0,"
              "  ADD COLUMN baseline_prohibited BIGINT NOT NULL DEFAULT 0;"
              "CREATE TABLE model_serving ("
              "  user_id TEXT PRIMARY KEY, version BIGINT NOT NULL,"
              "  pinned BIGINT NOT NULL, since_unix_ms BIGINT NOT NULL);"
              "INSERT INTO model_serving (user_id, version, pinned,"
              "  since_unix_ms) SELECT user_id, MAX(version), 0, 0"
              "  FROM models GROUP BY user_id;",
              // 7: as SQLite's.
              "ALTER TABLE models"
              "  ADD COLUMN contributors TEXT NOT NULL DEFAULT '';",
          },
  };
  return *migrations;
}

absl::StatusOr<std::unique_ptr<ModelStore>> ModelStore::Open(
    const std::string& spec, int versions_kept) {
  ASSIGN_OR_RETURN(std::unique_ptr<SqlDatabase> database,
                   OpenSqlDatabase(spec, Schema()));
  return std::unique_ptr<ModelStore>(
      new ModelStore(std::move(database), versions_kept));
}

namespace {

// Makes `version` the user's serving one, pinned or not, since the given
// time.
absl::Status WriteServing(SqlDatabase& database, const std::string& user_id,
                          int64_t version, bool pinned, int64_t since_unix_ms) {
  ASSIGN_OR_RETURN(
      SqlStatement serve,
      database.Prepare(
          "INSERT INTO model_serving (user_id, version, pinned, since_unix_ms)"
          " VALUES (?1, ?2, ?3, ?4) ON CONFLICT (user_id) DO UPDATE"
          " SET version = excluded.version, pinned = excluded.pinned,"
          " since_unix_ms = excluded.since_unix_ms"));
  return serve.Bind(1, user_id)
      .Bind(2, version)
      .Bind(3, static_cast<int64_t>(pinned ? 1 : 0))
      .Bind(4, since_unix_ms)
      .Run();
}

constexpr char kMetaColumns[] =
    "version, feedback_count, datapoints, train_loss, train_accuracy,"
    " trained_unix_ms, config, trained_from, promoted, rejection_reason,"
    " replay_points, replay_correct, replay_prohibited, new_prohibited,"
    " baseline, baseline_correct, baseline_prohibited, contributors";

// Reads kMetaColumns from column `first` on.
ModelMeta MetaAt(const SqlStatement& row, int first) {
  ModelMeta meta;
  int c = first;
  meta.version = row.ColumnInt(c++);
  meta.feedback_count = static_cast<int>(row.ColumnInt(c++));
  meta.datapoints = static_cast<int>(row.ColumnInt(c++));
  meta.train_loss = row.ColumnDouble(c++);
  meta.train_accuracy = row.ColumnDouble(c++);
  meta.trained_unix_ms = row.ColumnInt(c++);
  meta.config = row.ColumnText(c++);
  meta.trained_from = row.ColumnText(c++);
  meta.promoted = row.ColumnInt(c++) != 0;
  meta.rejection_reason = row.ColumnText(c++);
  meta.replay.points = static_cast<int>(row.ColumnInt(c++));
  meta.replay.correct = static_cast<int>(row.ColumnInt(c++));
  meta.replay.prohibited = static_cast<int>(row.ColumnInt(c++));
  meta.new_prohibited = static_cast<int>(row.ColumnInt(c++));
  meta.baseline = row.ColumnText(c++);
  meta.baseline_replay.points = meta.replay.points;
  meta.baseline_replay.correct = static_cast<int>(row.ColumnInt(c++));
  meta.baseline_replay.prohibited = static_cast<int>(row.ColumnInt(c++));
  meta.contributors = row.ColumnText(c++);
  return meta;
}

}  // namespace

absl::StatusOr<ModelMeta> ModelStore::Put(const std::string& user_id,
                                          const ModelRecord& record) {
  absl::MutexLock lock(&mutex_);
  return PutKeeping(user_id, record, versions_kept_);
}

void ModelStore::set_on_writable(std::function<void(bool)> on_writable) {
  absl::MutexLock lock(&mutex_);
  database_->set_write_listener(std::move(on_writable));
}

absl::StatusOr<int64_t> ModelStore::Replace(const std::string& user_id,
                                            const ModelRecord& record) {
  absl::MutexLock lock(&mutex_);
  ModelRecord serving = record;
  serving.meta.promoted = true;
  ASSIGN_OR_RETURN(const ModelMeta stored, PutKeeping(user_id, serving, 1));
  RETURN_IF_ERROR(database_->ScrubDeletedRows());
  return stored.version;
}

absl::StatusOr<ModelMeta> ModelStore::PutKeeping(const std::string& user_id,
                                                 const ModelRecord& record,
                                                 int kept_versions) {
  // Every failure here is the engine's.
  absl::StatusOr<ModelMeta> stored =
      PutInTransaction(user_id, record, kept_versions);
  database_->ReportWrite(stored.status());
  return stored;
}

absl::StatusOr<ModelMeta> ModelStore::PutInTransaction(
    const std::string& user_id, const ModelRecord& record, int kept_versions) {
  ASSIGN_OR_RETURN(SqlTransaction transaction,
                   SqlTransaction::Begin(*database_));
  // Replicas storing versions of one user take turns for the number.
  RETURN_IF_ERROR(
      database_->LockUntilCommit(LockSpace::kModelVersions, user_id));
  ASSIGN_OR_RETURN(SqlStatement next,
                   database_->Prepare(
                       "SELECT COALESCE(MAX(version), 0) + 1,"
                       " (SELECT COALESCE(MAX(pinned), 0) FROM model_serving"
                       "  WHERE user_id = ?1) FROM models WHERE user_id = ?1"));
  next.Bind(1, user_id);
  RETURN_IF_ERROR(next.Step().status());
  ModelMeta meta = record.meta;
  meta.version = next.ColumnInt(0);
  if (meta.promoted && next.ColumnInt(1) != 0) {
    // A rollback pinned what serves: this one is kept for the caregiver to
    // apply (UnpinModel), not served.
    meta.promoted = false;
    meta.rejection_reason = kPinnedReason;
  }
  ASSIGN_OR_RETURN(
      SqlStatement insert,
      database_->Prepare(absl::StrCat(
          "INSERT INTO models (user_id, blob, ", kMetaColumns,
          ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13,"
          " ?14, ?15, ?16, ?17, ?18, ?19, ?20)")));
  insert.Bind(1, user_id)
      .BindBlob(2, record.blob)
      .Bind(3, meta.version)
      .Bind(4, static_cast<int64_t>(meta.feedback_count))
      .Bind(5, static_cast<int64_t>(meta.datapoints))
      .Bind(6, meta.train_loss)
      .Bind(7, meta.train_accuracy)
      .Bind(8, meta.trained_unix_ms)
      .Bind(9, meta.config)
      .Bind(10, meta.trained_from)
      .Bind(11, static_cast<int64_t>(meta.promoted ? 1 : 0))
      .Bind(12, meta.rejection_reason)
      .Bind(13, static_cast<int64_t>(meta.replay.points))
      .Bind(14, static_cast<int64_t>(meta.replay.correct))
      .Bind(15, static_cast<int64_t>(meta.replay.prohibited))
      .Bind(16, static_cast<int64_t>(meta.new_prohibited))
      .Bind(17, meta.baseline)
      .Bind(18, static_cast<int64_t>(meta.baseline_replay.correct))
      .Bind(19, static_cast<int64_t>(meta.baseline_replay.prohibited))
      .Bind(20, meta.contributors);
  RETURN_IF_ERROR(insert.Run());
  if (meta.promoted) {
    RETURN_IF_ERROR(WriteServing(*database_, user_id, meta.version,
                                 /*pinned=*/false, meta.trained_unix_ms));
  }
  // The serving version stays, however old.
  ASSIGN_OR_RETURN(
      SqlStatement prune,
      database_->Prepare(
          "DELETE FROM models WHERE user_id = ?1 AND version <= ?2"
          " AND version NOT IN"
          " (SELECT version FROM model_serving WHERE user_id = ?1)"));
  RETURN_IF_ERROR(
      prune.Bind(1, user_id).Bind(2, meta.version - kept_versions).Run());
  RETURN_IF_ERROR(transaction.Commit());
  return meta;
}

absl::StatusOr<std::optional<ModelRecord>> ModelStore::Serving(
    const std::string& user_id, int64_t below) {
  absl::MutexLock lock(&mutex_);
  if (below == std::numeric_limits<int64_t>::max()) {
    return Row(user_id,
               "version = (SELECT version FROM model_serving"
               " WHERE user_id = ?1) AND version < ?2",
               below, /*with_blob=*/true);
  }
  return Row(user_id, "version < ?2 AND promoted = 1", below,
             /*with_blob=*/true);
}

absl::StatusOr<std::optional<ModelMeta>> ModelStore::LatestMeta(
    const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      std::optional<ModelRecord> record,
      Row(user_id, "version < ?2", std::numeric_limits<int64_t>::max(),
          /*with_blob=*/false));
  if (!record.has_value()) return std::nullopt;
  return std::move(record->meta);
}

absl::StatusOr<std::optional<ModelRecord>> ModelStore::Row(
    const std::string& user_id, const std::string& where, int64_t version,
    bool with_blob) {
  ASSIGN_OR_RETURN(SqlStatement select,
                   database_->Prepare(absl::StrCat(
                       "SELECT ", with_blob ? "blob" : "NULL", ", ",
                       kMetaColumns, " FROM models WHERE user_id = ?1 AND ",
                       where, " ORDER BY version DESC LIMIT 1")));
  select.Bind(1, user_id).Bind(2, version);
  ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return std::nullopt;
  ModelRecord record;
  if (with_blob) record.blob = select.ColumnBlob(0);
  record.meta = MetaAt(select, 1);
  return record;
}

absl::StatusOr<std::optional<ModelRecord>> ModelStore::Version(
    const std::string& user_id, int64_t version) {
  absl::MutexLock lock(&mutex_);
  return Row(user_id, "version = ?2", version, /*with_blob=*/true);
}

absl::StatusOr<std::vector<ModelMeta>> ModelStore::Versions(
    const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(absl::StrCat(
          "SELECT ", kMetaColumns,
          " FROM models WHERE user_id = ?1 ORDER BY version DESC")));
  select.Bind(1, user_id);
  std::vector<ModelMeta> versions;
  while (true) {
    ASSIGN_OR_RETURN(const bool row, select.Step());
    if (!row) break;
    versions.push_back(MetaAt(select, 0));
  }
  return versions;
}

absl::Status ModelStore::Serve(const std::string& user_id, int64_t version,
                               bool pinned) {
  absl::MutexLock lock(&mutex_);
  const absl::Status served = ServeInTransaction(user_id, version, pinned);
  // A version that is not stored is the caller's mistake, not the engine's.
  if (!absl::IsNotFound(served)) database_->ReportWrite(served);
  return served;
}

absl::Status ModelStore::ServeInTransaction(const std::string& user_id,
                                            int64_t version, bool pinned) {
  ASSIGN_OR_RETURN(SqlTransaction transaction,
                   SqlTransaction::Begin(*database_));
  {
    // Served once, it counts as promoted (a fallback may serve it again).
    ASSIGN_OR_RETURN(SqlStatement mark,
                     database_->Prepare("UPDATE models SET promoted = 1"
                                        " WHERE user_id = ?1 AND version = ?2"
                                        " RETURNING version"));
    mark.Bind(1, user_id).Bind(2, version);
    ASSIGN_OR_RETURN(const bool found, mark.Step());
    if (!found) {
      return absl::NotFoundError(
          absl::StrCat("version: no stored model version ", version));
    }
    RETURN_IF_ERROR(mark.Run());  // the statement ends before the next one
  }
  RETURN_IF_ERROR(WriteServing(*database_, user_id, version, pinned,
                               absl::ToUnixMillis(absl::Now())));
  return transaction.Commit();
}

absl::Status ModelStore::Unpin(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement unpin,
      database_->Prepare(
          "UPDATE model_serving SET pinned = 0 WHERE user_id = ?1"));
  return unpin.Bind(1, user_id).Run();
}

absl::StatusOr<int> ModelStore::DeleteAll(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  {
    ASSIGN_OR_RETURN(
        SqlStatement remove,
        database_->Prepare(
            "DELETE FROM models WHERE user_id = ?1 RETURNING version"));
    remove.Bind(1, user_id);
    while (true) {
      ASSIGN_OR_RETURN(bool row, remove.Step());
      if (!row) break;
      ++deleted;
    }
  }
  {
    ASSIGN_OR_RETURN(
        SqlStatement remove,
        database_->Prepare("DELETE FROM model_serving WHERE user_id = ?1"));
    RETURN_IF_ERROR(remove.Bind(1, user_id).Run());
  }
  // Also when nothing was left to delete: a repeated deletion after a
  // failed scrub completes it.
  RETURN_IF_ERROR(database_->ScrubDeletedRows());
  return deleted;
}

absl::StatusOr<ServingVersion> ModelStore::ServingOf(
    const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT version, pinned FROM model_serving WHERE user_id = ?1"));
  select.Bind(1, user_id);
  ASSIGN_OR_RETURN(const bool row, select.Step());
  if (!row) return ServingVersion{};
  return ServingVersion{select.ColumnInt(0), select.ColumnInt(1) != 0};
}

absl::StatusOr<bool> ModelStore::TryTrainingLease(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  return database_->TryLock(LockSpace::kTrainingLease, user_id);
}

void ModelStore::ReleaseTrainingLease(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  // A lease that cannot be given back ends with the connection.
  if (absl::Status released =
          database_->Unlock(LockSpace::kTrainingLease, user_id);
      !released.ok()) {
    Log(LogLevel::kWarning, "training_lease_not_released",
        {{"error", std::string(released.message())}});
  }
}

}  // namespace taaco
