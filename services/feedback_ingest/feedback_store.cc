#include "services/feedback_ingest/feedback_store.h"

#include <deque>
#include <map>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/audit/audit_log.h"
#include "common/storage/sql_transaction.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "google/protobuf/util/time_util.h"
#include "services/feedback_ingest/feedback_store_sql.h"
#include "services/feedback_ingest/feedback_validation.h"

namespace taaco {

const SqlMigrations& FeedbackStore::Schema() {
  static const auto* migrations = new SqlMigrations{
      .name = "feedback_ingest",
      .sqlite =
          {
              // 1: users, feedback, retrain outbox.
              "CREATE TABLE users ("
              "  user_id TEXT PRIMARY KEY, vocabulary BLOB NOT NULL);"
              "CREATE TABLE feedback ("
              "  feedback_id TEXT PRIMARY KEY, user_id TEXT NOT NULL,"
              "  client_request_id TEXT NOT NULL, sequence INTEGER NOT NULL,"
              "  record BLOB NOT NULL, received_unix_ms INTEGER NOT NULL,"
              "  UNIQUE (user_id, client_request_id));"
              "CREATE INDEX feedback_by_user ON feedback (user_id, sequence);"
              "CREATE TABLE retrain_outbox ("
              "  user_id TEXT PRIMARY KEY, generation INTEGER NOT NULL,"
              "  requested_unix_ms INTEGER NOT NULL);",
              // 2: the last sequence given per user, so that deleting the
              // newest record does not hand its number (a page token) to
              // the next one.
              "CREATE TABLE feedback_sequences ("
              "  user_id TEXT PRIMARY KEY, last INTEGER NOT NULL);"
              "INSERT INTO feedback_sequences (user_id, last)"
              "  SELECT user_id, MAX(sequence) FROM feedback GROUP BY user_id;",
              // 3: consent to contribute to the population prior (absent:
              // no).
              "CREATE TABLE prior_consent ("
              "  user_id TEXT PRIMARY KEY, contribute INTEGER NOT NULL,"
              "  updated_unix_ms INTEGER NOT NULL);",
              // 4: the decision a record corrects (CorrectDecision).
              "ALTER TABLE feedback"
              "  ADD COLUMN decision_id TEXT NOT NULL DEFAULT '';"
              "CREATE INDEX feedback_by_decision"
              "  ON feedback (user_id, decision_id);",
              // 5: the audit log (AuditLog).
              AuditLog::Schema(SqlDialect::kSqlite),
          },
      .postgres =
          {
              // 1: the schema SQLite reaches at its version 3.
              "CREATE TABLE users ("
              "  user_id TEXT PRIMARY KEY, vocabulary BYTEA NOT NULL);"
              "CREATE TABLE feedback ("
              "  feedback_id TEXT PRIMARY KEY, user_id TEXT NOT NULL,"
              "  client_request_id TEXT NOT NULL, sequence BIGINT NOT NULL,"
              "  record BYTEA NOT NULL, received_unix_ms BIGINT NOT NULL,"
              "  UNIQUE (user_id, client_request_id));"
              "CREATE INDEX feedback_by_user ON feedback (user_id, sequence);"
              "CREATE TABLE retrain_outbox ("
              "  user_id TEXT PRIMARY KEY, generation BIGINT NOT NULL,"
              "  requested_unix_ms BIGINT NOT NULL);"
              "CREATE TABLE feedback_sequences ("
              "  user_id TEXT PRIMARY KEY, last BIGINT NOT NULL);"
              "CREATE TABLE prior_consent ("
              "  user_id TEXT PRIMARY KEY, contribute BIGINT NOT NULL,"
              "  updated_unix_ms BIGINT NOT NULL);",
              // 2, 3: as SQLite's 4 and 5.
              "ALTER TABLE feedback"
              "  ADD COLUMN decision_id TEXT NOT NULL DEFAULT '';"
              "CREATE INDEX feedback_by_decision"
              "  ON feedback (user_id, decision_id);",
              AuditLog::Schema(SqlDialect::kPostgres),
          },
  };
  return *migrations;
}

namespace feedback_store_internal {

int64_t NowMillis() { return absl::ToUnixMillis(absl::Now()); }

absl::StatusOr<Vocabulary> ParseStoredVocabulary(const std::string& user_id,
                                                 const std::string& blob) {
  v1::Vocabulary proto;
  if (!proto.ParseFromString(blob)) {
    return absl::DataLossError(
        absl::StrCat("vocabulary of ", user_id, " is corrupt"));
  }
  return VocabularyFromProto(proto);
}

}  // namespace feedback_store_internal

using feedback_store_internal::kRetrainBumpSql;
using feedback_store_internal::kVocabularySql;
using feedback_store_internal::NowMillis;
using feedback_store_internal::ParseStoredVocabulary;

absl::StatusOr<std::unique_ptr<FeedbackStore>> FeedbackStore::Open(
    const std::string& spec, Vocabulary factory_vocabulary) {
  // Submissions are checked against vocabularies assumed within limits.
  if (absl::Status s = ValidateVocabulary(factory_vocabulary, "vocabulary");
      !s.ok()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "the factory vocabulary exceeds the limits: ", s.message()));
  }
  ASSIGN_OR_RETURN(std::unique_ptr<SqlDatabase> database,
                   OpenSqlDatabase(spec, Schema()));
  std::unique_ptr<FeedbackStore> store(
      new FeedbackStore(std::move(database), std::move(factory_vocabulary)));
  store->writer_ = std::thread([s = store.get()] { s->WriterLoop(); });
  return store;
}

FeedbackStore::~FeedbackStore() {
  {
    absl::MutexLock lock(&queue_mutex_);
    stopping_ = true;
  }
  writer_.join();
}

absl::Status FeedbackStore::CorruptRecord(absl::string_view feedback_id,
                                          int64_t sequence) {
  Log(LogLevel::kError, "corrupt_feedback_record",
      {{"feedback_id", std::string(feedback_id)},
       {"sequence", std::to_string(sequence)}});
  if (on_corrupt_record_) on_corrupt_record_();
  return absl::DataLossError(
      absl::StrCat("feedback record ", feedback_id, " (sequence ", sequence,
                   ") is corrupt and cannot be read; delete it "
                   "(DeleteFeedback) or restore the database from a backup"));
}

absl::StatusOr<FeedbackStore::WriteResult> FeedbackStore::Write(WriteJob job) {
  QueuedJob queued;
  queued.job = std::move(job);
  {
    absl::MutexLock lock(&queue_mutex_);
    if (stopping_)
      return absl::UnavailableError("feedback store is shutting down");
    queue_.push_back(&queued);
  }
  queued.done.WaitForNotification();
  return std::move(queued.result);
}

absl::StatusOr<Vocabulary> FeedbackStore::LoadVocabulary(
    const std::string& user_id) {
  if (const Vocabulary* cached = vocabularies_.Find(user_id)) return *cached;
  ASSIGN_OR_RETURN(SqlStatement select, database_->Prepare(kVocabularySql));
  select.Bind(1, user_id);
  ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return factory_vocabulary_;
  absl::StatusOr<Vocabulary> vocabulary =
      ParseStoredVocabulary(user_id, select.ColumnBlob(0));
  if (vocabulary.ok() && !shared_database_) {
    vocabularies_.Put(user_id, *vocabulary);
  }
  return vocabulary;
}

absl::StatusOr<int64_t> FeedbackStore::BumpRetrain(const std::string& user_id) {
  ASSIGN_OR_RETURN(SqlStatement upsert, database_->Prepare(kRetrainBumpSql));
  upsert.Bind(1, user_id).Bind(2, NowMillis());
  ASSIGN_OR_RETURN(const bool row, upsert.Step());
  if (!row) return absl::InternalError("outbox upsert returned nothing");
  const int64_t generation = upsert.ColumnInt(0);
  RETURN_IF_ERROR(upsert.Run());  // the statement ends before the next one
  return generation;
}

absl::Status FeedbackStore::LockUser(const std::string& user_id) {
  // Replicas changing one user's rows take turns (the vocabulary is read,
  // changed and written back); other users are not held up.
  return database_->LockUntilCommit(LockSpace::kUserFeedback, user_id);
}

absl::StatusOr<FeedbackStore::PriorConsent> FeedbackStore::GetPriorConsent(
    const std::string& user_id) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare("SELECT contribute, updated_unix_ms FROM prior_consent"
                         " WHERE user_id = ?1"));
  select.Bind(1, user_id);
  ASSIGN_OR_RETURN(bool row, select.Step());
  PriorConsent consent;
  if (row) {
    consent.contribute = select.ColumnInt(0) != 0;
    consent.updated_unix_ms = select.ColumnInt(1);
  }
  return consent;
}

absl::StatusOr<std::vector<std::string>> FeedbackStore::ListPriorContributors(
    const std::string& after, int limit) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(SqlStatement select,
                   database_->Prepare(
                       "SELECT user_id FROM prior_consent WHERE contribute = 1"
                       " AND user_id > ?1 ORDER BY user_id LIMIT ?2"));
  select.Bind(1, after).Bind(2, static_cast<int64_t>(limit));
  std::vector<std::string> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    out.push_back(select.ColumnText(0));
  }
  return out;
}

absl::StatusOr<Vocabulary> FeedbackStore::GetVocabulary(
    const std::string& user_id) {
  absl::MutexLock lock(&database_mutex_);
  return LoadVocabulary(user_id);
}

absl::StatusOr<std::vector<v1::Feedback>> FeedbackStore::List(
    const std::string& user_id, int64_t after, int limit) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare("SELECT record, feedback_id, sequence FROM feedback "
                         "WHERE user_id = ?1"
                         " AND sequence > ?2 ORDER BY sequence LIMIT ?3"));
  select.Bind(1, user_id).Bind(2, after).Bind(3, static_cast<int64_t>(limit));
  std::vector<v1::Feedback> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    v1::Feedback record;
    if (!record.ParseFromString(select.ColumnBlob(0))) {
      return CorruptRecord(select.ColumnText(1), select.ColumnInt(2));
    }
    out.push_back(std::move(record));
  }
  return out;
}

absl::StatusOr<v1::Feedback> FeedbackStore::Get(
    const std::string& user_id, const std::string& feedback_id) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT record, sequence FROM feedback WHERE user_id = ?1 AND"
          " feedback_id = ?2"));
  select.Bind(1, user_id).Bind(2, feedback_id);
  ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) {
    return absl::NotFoundError(absl::StrCat(
        "feedback_id: no feedback ", feedback_id, " for user ", user_id));
  }
  v1::Feedback record;
  if (!record.ParseFromString(select.ColumnBlob(0))) {
    return CorruptRecord(feedback_id, select.ColumnInt(1));
  }
  return record;
}

absl::StatusOr<std::vector<v1::Correction>> FeedbackStore::ListCorrections(
    const std::string& user_id, const std::vector<std::string>& decision_ids) {
  absl::MutexLock lock(&database_mutex_);
  std::vector<v1::Correction> corrections;
  for (const std::string& decision_id : decision_ids) {
    ASSIGN_OR_RETURN(
        SqlStatement select,
        database_->Prepare(
            "SELECT feedback_id, received_unix_ms FROM feedback"
            " WHERE user_id = ?1 AND decision_id = ?2 ORDER BY sequence"));
    select.Bind(1, user_id).Bind(2, decision_id);
    while (true) {
      ASSIGN_OR_RETURN(const bool row, select.Step());
      if (!row) break;
      v1::Correction& correction = corrections.emplace_back();
      correction.set_decision_id(decision_id);
      correction.set_feedback_id(select.ColumnText(0));
      *correction.mutable_received_at() =
          google::protobuf::util::TimeUtil::MillisecondsToTimestamp(
              select.ColumnInt(1));
    }
  }
  return corrections;
}

void FeedbackStore::set_on_writable(std::function<void(bool)> on_writable) {
  absl::MutexLock lock(&database_mutex_);
  database_->set_write_listener(std::move(on_writable));
}

absl::StatusOr<int64_t> FeedbackStore::Delete(const std::string& user_id,
                                              const std::string& feedback_id) {
  absl::MutexLock lock(&database_mutex_);
  absl::StatusOr<SqlTransaction> transaction =
      SqlTransaction::Begin(*database_);
  if (!transaction.ok()) {
    database_->ReportWrite(transaction.status());
    return transaction.status();
  }
  RETURN_IF_ERROR(LockUser(user_id));
  {
    ASSIGN_OR_RETURN(SqlStatement remove,
                     database_->Prepare("DELETE FROM feedback WHERE user_id = "
                                        "?1 AND feedback_id = ?2 RETURNING 1"));
    remove.Bind(1, user_id).Bind(2, feedback_id);
    ASSIGN_OR_RETURN(const bool found, remove.Step());
    if (!found) {
      return absl::NotFoundError(absl::StrCat(
          "feedback_id: no feedback ", feedback_id, " for user ", user_id));
    }
    RETURN_IF_ERROR(remove.Run());  // the statement ends before the next one
  }
  ASSIGN_OR_RETURN(const int64_t generation, BumpRetrain(user_id));
  const absl::Status committed = transaction->Commit();
  database_->ReportWrite(committed);
  RETURN_IF_ERROR(committed);
  return generation;
}

absl::StatusOr<FeedbackStore::DeletedUser> FeedbackStore::DeleteUser(
    const std::string& user_id) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(DeletedUser deleted, DeleteUserRows(user_id));
  vocabularies_.Erase(user_id);
  // After the statements above are finalized: a checkpoint cannot run
  // past a statement still open on the connection.
  if (absl::Status s = database_->ScrubDeletedRows(); !s.ok()) return s;
  return deleted;
}

absl::StatusOr<FeedbackStore::DeletedUser> FeedbackStore::DeleteUserRows(
    const std::string& user_id) {
  // Every failure here is the engine's.
  absl::StatusOr<DeletedUser> deleted = DeleteUserRowsInTransaction(user_id);
  database_->ReportWrite(deleted.status());
  return deleted;
}

absl::StatusOr<FeedbackStore::DeletedUser>
FeedbackStore::DeleteUserRowsInTransaction(const std::string& user_id) {
  ASSIGN_OR_RETURN(SqlTransaction transaction,
                   SqlTransaction::Begin(*database_));
  RETURN_IF_ERROR(LockUser(user_id));
  DeletedUser deleted;
  {
    ASSIGN_OR_RETURN(
        SqlStatement count,
        database_->Prepare("SELECT count(*) FROM feedback WHERE user_id = ?1"));
    count.Bind(1, user_id);
    RETURN_IF_ERROR(count.Step().status());
    deleted.feedback_deleted = static_cast<int>(count.ColumnInt(0));
  }
  for (const char* remove : {
           "DELETE FROM feedback WHERE user_id = ?1",
           "DELETE FROM users WHERE user_id = ?1",
           // A person who withdrew is forgotten entirely, their numbering
           // too.
           "DELETE FROM feedback_sequences WHERE user_id = ?1",
           // Their consent goes with them: a user id used again starts
           // without it.
           "DELETE FROM prior_consent WHERE user_id = ?1",
       }) {
    ASSIGN_OR_RETURN(SqlStatement statement, database_->Prepare(remove));
    RETURN_IF_ERROR(statement.Bind(1, user_id).Run());
  }
  ASSIGN_OR_RETURN(deleted.retrain_generation, BumpRetrain(user_id));
  RETURN_IF_ERROR(transaction.Commit());
  return deleted;
}

absl::Status FeedbackStore::FinishUserDeletion(const std::string& user_id,
                                               int64_t generation) {
  if (absl::Status s = CompleteRetrain(user_id, generation); !s.ok()) return s;
  absl::MutexLock lock(&database_mutex_);
  return database_->ScrubDeletedRows();
}

absl::StatusOr<int64_t> FeedbackStore::CountPendingRetrains() {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(SqlStatement count,
                   database_->Prepare("SELECT count(*) FROM retrain_outbox"));
  ASSIGN_OR_RETURN(const bool row, count.Step());
  return row ? count.ColumnInt(0) : 0;
}

absl::StatusOr<std::vector<FeedbackStore::PendingRetrain>>
FeedbackStore::PendingRetrains() {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT user_id, generation FROM retrain_outbox ORDER BY "
          "requested_unix_ms"));
  std::vector<PendingRetrain> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    out.push_back({select.ColumnText(0), select.ColumnInt(1)});
  }
  return out;
}

absl::Status FeedbackStore::CompleteRetrain(const std::string& user_id,
                                            int64_t generation) {
  absl::MutexLock lock(&database_mutex_);
  ASSIGN_OR_RETURN(SqlStatement remove,
                   database_->Prepare("DELETE FROM retrain_outbox WHERE "
                                      "user_id = ?1 AND generation <= ?2"));
  return remove.Bind(1, user_id).Bind(2, generation).Run();
}

absl::StatusOr<FeedbackStore::RetrainClaim> FeedbackStore::ClaimRetrain(
    const std::string& user_id) {
  absl::MutexLock lock(&database_mutex_);
  RetrainClaim claim;
  ASSIGN_OR_RETURN(const bool taken,
                   database_->TryLock(LockSpace::kRetrainClaim, user_id));
  if (!taken) return claim;
  claim.claimed = true;
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT generation FROM retrain_outbox WHERE user_id = ?1"));
  select.Bind(1, user_id);
  ASSIGN_OR_RETURN(bool row, select.Step());
  if (row) claim.generation = select.ColumnInt(0);
  return claim;
}

absl::Status FeedbackStore::ReleaseRetrain(const std::string& user_id) {
  absl::MutexLock lock(&database_mutex_);
  return database_->Unlock(LockSpace::kRetrainClaim, user_id);
}

}  // namespace taaco
