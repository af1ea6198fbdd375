// FeedbackStore's writer: one thread takes every job queued meanwhile,
// reads what the batch's users have in one exchange with the database,
// plans each job against that state in memory (feedback_batch_plan.h),
// writes everything in a second exchange and commits once (the group
// commit).
#include <map>
#include <random>
#include <set>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/storage/sql_transaction.h"
#include "common/util/status_macros.h"
#include "services/feedback_ingest/feedback_store.h"
#include "services/feedback_ingest/feedback_store_sql.h"

namespace taaco {
namespace {

using feedback_store_internal::kRetrainBumpSql;
using feedback_store_internal::kVocabularySql;
using feedback_store_internal::NowMillis;
using feedback_store_internal::ParseStoredVocabulary;

constexpr char kVocabularyUpsertSql[] =
    "INSERT INTO users (user_id, vocabulary) VALUES (?1, ?2)"
    " ON CONFLICT (user_id) DO UPDATE SET vocabulary = excluded.vocabulary";

constexpr char kSequenceSql[] =
    "SELECT last FROM feedback_sequences WHERE user_id = ?1";

constexpr char kSequenceUpsertSql[] =
    "INSERT INTO feedback_sequences (user_id, last) VALUES (?1, ?2)"
    " ON CONFLICT (user_id) DO UPDATE SET last = excluded.last";

constexpr char kFeedbackByRequestSql[] =
    "SELECT feedback_id, sequence, record FROM feedback"
    " WHERE user_id = ?1 AND client_request_id = ?2";

// Returns a row only if it inserted (the unique constraint decides).
constexpr char kInsertFeedbackSql[] =
    "INSERT INTO feedback (feedback_id, user_id, client_request_id,"
    " sequence, record, received_unix_ms, decision_id)"
    " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)"
    " ON CONFLICT (user_id, client_request_id) DO NOTHING"
    " RETURNING 1";

constexpr char kPriorConsentUpsertSql[] =
    "INSERT INTO prior_consent (user_id, contribute, updated_unix_ms)"
    " VALUES (?1, ?2, ?3) ON CONFLICT (user_id) DO UPDATE SET"
    " contribute = excluded.contribute,"
    " updated_unix_ms = excluded.updated_unix_ms";

std::string NewFeedbackId() {
  thread_local std::mt19937_64 rng(
      std::random_device{}() ^
      std::hash<std::thread::id>()(std::this_thread::get_id()));
  return absl::StrFormat("fb_%016x", rng());
}

}  // namespace

void FeedbackStore::WriterLoop() {
  while (true) {
    std::vector<QueuedJob*> batch;
    {
      absl::MutexLock lock(&queue_mutex_);
      queue_mutex_.Await(absl::Condition(
          +[](FeedbackStore* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->queue_mutex_) {
            return s->stopping_ || !s->queue_.empty();
          },
          this));
      if (queue_.empty()) return;
      // Everything that queued up while the last commit's fsync ran.
      while (!queue_.empty() && batch.size() < kMaxBatchJobs) {
        batch.push_back(queue_.front());
        queue_.pop_front();
      }
    }
    absl::MutexLock lock(&database_mutex_);
    const absl::Status status = [&]() -> absl::Status {
      ASSIGN_OR_RETURN(SqlTransaction transaction,
                       SqlTransaction::Begin(*database_));
      RETURN_IF_ERROR(ApplyBatch(batch));
      if (!database_->InTransaction()) {
        // SQLite rolled the transaction back by itself (a full disk, an
        // I/O error).
        return absl::UnavailableError(
            "storage: the transaction was rolled back");
      }
      return transaction.Commit();
    }();
    // A batch fails only for the engine's reasons (jobs fail alone).
    database_->ReportWrite(status);
    if (!status.ok()) {
      for (QueuedJob* queued : batch) {
        vocabularies_.Erase(queued->job.user_id);  // reloads what was committed
        // Nothing of the batch is stored: every caller may retry.
        queued->result = absl::UnavailableError(
            absl::StrCat("feedback not stored: ", status.message()));
      }
    }
    for (QueuedJob* queued : batch) queued->done.Notify();
  }
}

// Statements run together (SqlDatabase::RunPipelined), kept at stable
// addresses until their rows are read.
class FeedbackStore::StatementList {
 public:
  explicit StatementList(SqlDatabase& database) : database_(database) {}

  absl::StatusOr<SqlStatement*> Add(absl::string_view sql) {
    ASSIGN_OR_RETURN(SqlStatement statement, database_.Prepare(sql));
    return Add(std::move(statement));
  }
  SqlStatement* Add(SqlStatement statement) {
    owned_.push_back(std::move(statement));
    order_.push_back(&owned_.back());
    return order_.back();
  }
  absl::Status Run() {
    if (order_.empty()) return absl::OkStatus();
    return database_.RunPipelined(order_);
  }

 private:
  SqlDatabase& database_;
  std::deque<SqlStatement> owned_;
  std::vector<SqlStatement*> order_;
};

// A job that passed planning, with the statements that store it.
struct FeedbackStore::AcceptedJob {
  QueuedJob* queued = nullptr;
  JobPlan plan;
  std::vector<SqlStatement*> inserts;
  SqlStatement* retrain_bump = nullptr;
};

// What a batch reads of one user and then carries from job to job.
struct FeedbackStore::BatchUser {
  // The client_request_ids the batch's jobs name.
  std::set<std::string> named_requests;
  BatchUserState state;
};

absl::Status FeedbackStore::ReadBatchUsers(
    std::map<std::string, BatchUser>& users) {
  struct Reads {
    SqlStatement* vocabulary = nullptr;  // none: cached
    SqlStatement* sequence = nullptr;
    std::vector<std::pair<std::string, SqlStatement*>> requests;
  };
  StatementList statements(*database_);
  std::vector<Reads> reads;
  // In user id order, so replicas take the users' locks in one order and
  // never wait on each other in a cycle.
  for (auto& [user_id, user] : users) {
    Reads& read = reads.emplace_back();
    // Replicas changing one user's rows take turns (the vocabulary and the
    // numbering are read, changed and written back); other users are not
    // held up.
    ASSIGN_OR_RETURN(
        std::optional<SqlStatement> lock,
        database_->PrepareLockUntilCommit(LockSpace::kUserFeedback, user_id));
    if (lock.has_value()) statements.Add(*std::move(lock));
    if (const Vocabulary* cached =
            shared_database_ ? nullptr : vocabularies_.Find(user_id)) {
      user.state.vocabulary = *cached;
    } else {
      ASSIGN_OR_RETURN(SqlStatement * select, statements.Add(kVocabularySql));
      read.vocabulary = &select->Bind(1, user_id);
    }
    ASSIGN_OR_RETURN(SqlStatement * sequence, statements.Add(kSequenceSql));
    read.sequence = &sequence->Bind(1, user_id);
    for (const std::string& request_id : user.named_requests) {
      // A malformed id fails its job's validation, not the batch's query.
      if (!ValidateId(request_id, "client_request_id").ok()) continue;
      ASSIGN_OR_RETURN(SqlStatement * find,
                       statements.Add(kFeedbackByRequestSql));
      find->Bind(1, user_id).Bind(2, request_id);
      read.requests.emplace_back(request_id, find);
    }
  }
  RETURN_IF_ERROR(statements.Run());
  auto read = reads.begin();
  for (auto& [user_id, batch_user] : users) {
    BatchUserState& user = batch_user.state;
    if (read->vocabulary != nullptr) {
      ASSIGN_OR_RETURN(bool row, read->vocabulary->Step());
      if (!row) {
        user.vocabulary = factory_vocabulary_;
        user.has_own_vocabulary = false;
      } else if (absl::StatusOr<Vocabulary> stored = ParseStoredVocabulary(
                     user_id, read->vocabulary->ColumnBlob(0));
                 !stored.ok()) {
        user.readable = stored.status();
      } else {
        user.vocabulary = *std::move(stored);
        if (!shared_database_) vocabularies_.Put(user_id, user.vocabulary);
      }
    }
    ASSIGN_OR_RETURN(bool row, read->sequence->Step());
    user.stored_last_sequence = row ? read->sequence->ColumnInt(0) : 0;
    user.last_sequence = user.stored_last_sequence;
    for (const auto& [request_id, find] : read->requests) {
      ASSIGN_OR_RETURN(bool found, find->Step());
      if (found) {
        v1::Feedback stored;
        if (!stored.ParseFromString(find->ColumnBlob(2))) {
          return absl::DataLossError("a stored feedback record does not parse");
        }
        user.requests[request_id] = {find->ColumnText(0), find->ColumnInt(1),
                                     true, SubmissionContent(stored)};
      }
    }
    ++read;
  }
  return absl::OkStatus();
}

absl::Status FeedbackStore::AddJobWrites(const WriteJob& job, int64_t now_ms,
                                         AcceptedJob& accepted,
                                         StatementList& writes) {
  for (const v1::Feedback& record : accepted.plan.records) {
    // A repeat of a client_request_id that got past the user's lock
    // inserts nothing (the unique constraint decides) and fails the
    // batch, whose retry then finds it.
    ASSIGN_OR_RETURN(SqlStatement * insert, writes.Add(kInsertFeedbackSql));
    insert->Bind(1, record.feedback_id())
        .Bind(2, job.user_id)
        .Bind(3, record.client_request_id())
        .Bind(4, record.sequence())
        .BindBlob(5, record.SerializeAsString())
        .Bind(6, now_ms)
        .Bind(7, job.decision_id);
    accepted.inserts.push_back(insert);
  }
  if (accepted.plan.bump_retrain) {
    // One generation per job, as each job is a change of its own.
    ASSIGN_OR_RETURN(SqlStatement * bump, writes.Add(kRetrainBumpSql));
    bump->Bind(1, job.user_id).Bind(2, now_ms);
    accepted.retrain_bump = bump;
  }
  if (job.prior_consent.has_value()) {
    ASSIGN_OR_RETURN(SqlStatement * consent,
                     writes.Add(kPriorConsentUpsertSql));
    consent->Bind(1, job.user_id)
        .Bind(2, static_cast<int64_t>(*job.prior_consent ? 1 : 0))
        .Bind(3, now_ms);
  }
  return absl::OkStatus();
}

absl::Status FeedbackStore::ApplyBatch(const std::vector<QueuedJob*>& batch) {
  // Two exchanges with the database for the whole batch: everything it
  // must read, then everything it writes.
  std::map<std::string, BatchUser> users;
  for (QueuedJob* queued : batch) {
    BatchUser& user = users[queued->job.user_id];
    for (const v1::SubmitFeedbackRequest& submission :
         queued->job.submissions) {
      user.named_requests.insert(submission.client_request_id());
    }
  }
  RETURN_IF_ERROR(ReadBatchUsers(users));

  StatementList writes(*database_);
  std::vector<AcceptedJob> accepted;
  const int64_t now = NowMillis();
  for (QueuedJob* queued : batch) {
    JobPlan plan = PlanFeedbackJob(
        queued->job, users[queued->job.user_id].state, now, NewFeedbackId);
    if (!plan.refused.ok()) {
      queued->result = std::move(plan.refused);
      continue;
    }
    AcceptedJob& job = accepted.emplace_back();
    job.queued = queued;
    job.plan = std::move(plan);
    RETURN_IF_ERROR(AddJobWrites(queued->job, now, job, writes));
  }
  for (auto& [user_id, batch_user] : users) {
    const BatchUserState& user = batch_user.state;
    if (user.vocabulary_changed) {
      ASSIGN_OR_RETURN(SqlStatement * upsert, writes.Add(kVocabularyUpsertSql));
      upsert->Bind(1, user_id)
          .BindBlob(2, VocabularyToProto(user.vocabulary).SerializeAsString());
      // Dropped again if the batch fails (WriterLoop).
      if (!shared_database_) vocabularies_.Put(user_id, user.vocabulary);
    }
    if (user.last_sequence != user.stored_last_sequence) {
      ASSIGN_OR_RETURN(SqlStatement * upsert, writes.Add(kSequenceUpsertSql));
      upsert->Bind(1, user_id).Bind(2, user.last_sequence);
    }
  }
  RETURN_IF_ERROR(writes.Run());
  for (AcceptedJob& planned : accepted) {
    for (SqlStatement* insert : planned.inserts) {
      ASSIGN_OR_RETURN(bool inserted, insert->Step());
      if (!inserted) {
        return absl::AbortedError("feedback: a concurrent write won");
      }
    }
    if (planned.retrain_bump != nullptr) {
      ASSIGN_OR_RETURN(bool row, planned.retrain_bump->Step());
      if (!row) return absl::InternalError("outbox upsert returned nothing");
      planned.plan.result.retrain_generation =
          planned.retrain_bump->ColumnInt(0);
    }
    planned.queued->result = std::move(planned.plan.result);
  }
  return absl::OkStatus();
}

}  // namespace taaco
