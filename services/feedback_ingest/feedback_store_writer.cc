// FeedbackStore's writer: one thread takes every job queued meanwhile,
// reads what the batch's users have in one exchange with the database,
// plans each job against that state in memory, writes everything in a
// second exchange and commits once (the group commit).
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
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/time_util.h"
#include "services/feedback_ingest/feedback_store.h"
#include "services/feedback_ingest/feedback_store_sql.h"
#include "services/feedback_ingest/feedback_validation.h"

namespace taaco {
namespace {

using feedback_store_internal::kRetrainBumpSql;
using feedback_store_internal::kVocabularySql;
using feedback_store_internal::NowMillis;
using feedback_store_internal::ParseStoredVocabulary;

std::string NewFeedbackId() {
  thread_local std::mt19937_64 rng(
      std::random_device{}() ^
      std::hash<std::thread::id>()(std::this_thread::get_id()));
  return absl::StrFormat("fb_%016x", rng());
}

v1::Feedback NewRecord(const std::string& user_id,
                       const v1::SubmitFeedbackRequest& submission,
                       int64_t sequence, int64_t now_ms) {
  v1::Feedback record;
  record.set_feedback_id(NewFeedbackId());
  record.set_user_id(user_id);
  record.set_client_request_id(submission.client_request_id());
  *record.mutable_task() = submission.task();
  *record.mutable_preferences() = submission.preferences();
  *record.mutable_new_concepts() = submission.new_concepts();
  *record.mutable_received_at() =
      google::protobuf::util::TimeUtil::MillisecondsToTimestamp(now_ms);
  record.set_sequence(sequence);
  return record;
}

// What a client_request_id stands for: the feedback's own fields, as
// validated (normalized), in one comparable string.
std::string SubmissionContent(
    const v1::Task& task,
    const google::protobuf::RepeatedPtrField<v1::Preference>& preferences,
    const google::protobuf::RepeatedPtrField<v1::ConceptDefinition>&
        new_concepts,
    const std::string& decision_id) {
  v1::Feedback content;
  content.set_decision_id(decision_id);
  *content.mutable_task() = task;
  *content.mutable_preferences() = preferences;
  *content.mutable_new_concepts() = new_concepts;
  std::string out;
  google::protobuf::io::StringOutputStream stream(&out);
  google::protobuf::io::CodedOutputStream coded(&stream);
  coded.SetSerializationDeterministic(true);
  content.SerializeToCodedStream(&coded);
  coded.Trim();
  return out;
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

// A job that passed validation, with the statements that store it.
struct FeedbackStore::AcceptedJob {
  QueuedJob* queued = nullptr;
  WriteResult result;
  std::vector<SqlStatement*> inserts;
  SqlStatement* retrain_bump = nullptr;
};

// What a batch knows of one user: read once, under the user's lock, at the
// batch's start, and carried from each job to the next.
struct FeedbackStore::BatchUser {
  // The client_request_ids the batch's jobs name.
  std::set<std::string> named_requests;

  absl::Status readable = absl::OkStatus();  // DATA_LOSS: corrupt vocabulary
  Vocabulary vocabulary;
  // False while the user has the factory vocabulary (no row of their own).
  bool has_own_vocabulary = true;
  bool vocabulary_changed = false;
  int64_t stored_last_sequence = 0;
  int64_t last_sequence = 0;
  // Of the named client_request_ids, those stored before the batch or by
  // one of its jobs.
  absl::flat_hash_map<std::string, SubmitResult> requests;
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
      user.vocabulary = *cached;
    } else {
      ASSIGN_OR_RETURN(SqlStatement * select, statements.Add(kVocabularySql));
      read.vocabulary = &select->Bind(1, user_id);
    }
    ASSIGN_OR_RETURN(
        SqlStatement * sequence,
        statements.Add(
            "SELECT last FROM feedback_sequences WHERE user_id = ?1"));
    read.sequence = &sequence->Bind(1, user_id);
    for (const std::string& request_id : user.named_requests) {
      // A malformed id fails its job's validation, not the batch's query.
      if (!ValidateId(request_id, "client_request_id").ok()) continue;
      ASSIGN_OR_RETURN(
          SqlStatement * find,
          statements.Add("SELECT feedback_id, sequence, record FROM feedback"
                         " WHERE user_id = ?1 AND client_request_id = ?2"));
      find->Bind(1, user_id).Bind(2, request_id);
      read.requests.emplace_back(request_id, find);
    }
  }
  if (absl::Status s = statements.Run(); !s.ok()) return s;
  auto read = reads.begin();
  for (auto& [user_id, user] : users) {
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
        user.requests[request_id] = {
            find->ColumnText(0), find->ColumnInt(1), true,
            SubmissionContent(stored.task(), stored.preferences(),
                              stored.new_concepts(), stored.decision_id())};
      }
    }
    ++read;
  }
  return absl::OkStatus();
}

absl::Status FeedbackStore::PlanJob(QueuedJob& queued, BatchUser& user,
                                    StatementList& writes,
                                    std::vector<AcceptedJob>& accepted) {
  const WriteJob& job = queued.job;
  if (!user.readable.ok()) {
    queued.result = user.readable;
    return absl::OkStatus();
  }
  Vocabulary current = job.replace_vocabulary.value_or(user.vocabulary);
  v1::SubmitFeedbackRequest concepts_only;
  for (const v1::ConceptDefinition& definition : job.add_concepts) {
    *concepts_only.add_new_concepts() = definition;
  }
  current = WithNewConcepts(current, concepts_only);
  bool changed =
      job.replace_vocabulary.has_value() || !job.add_concepts.empty();
  int64_t sequence = user.last_sequence;
  const int64_t now = NowMillis();
  AcceptedJob planned;
  planned.queued = &queued;
  std::vector<v1::Feedback> records;
  absl::flat_hash_map<std::string, SubmitResult> stored_by_job;
  absl::Status invalid = absl::OkStatus();
  for (const v1::SubmitFeedbackRequest& raw : job.submissions) {
    // Against the vocabulary it is stored with: nothing another replica
    // or an earlier job changed since can slip between check and write.
    v1::SubmitFeedbackRequest submission;
    invalid = ValidateFeedback(raw, current, &submission);
    if (!invalid.ok()) break;
    const std::string& request_id = submission.client_request_id();
    const SubmitResult* known = nullptr;
    if (auto it = stored_by_job.find(request_id); it != stored_by_job.end()) {
      known = &it->second;
    } else if (auto it = user.requests.find(request_id);
               it != user.requests.end()) {
      known = &it->second;
    }
    const std::string content =
        SubmissionContent(submission.task(), submission.preferences(),
                          submission.new_concepts(), job.decision_id);
    if (known != nullptr) {
      if (known->content != content) {
        // Acknowledging it as a repeat would drop its content unseen.
        invalid = absl::AlreadyExistsError(absl::StrCat(
            "client_request_id: \"", request_id,
            "\" was already used for other feedback (", known->feedback_id,
            "); reuse an id only to retry the same submission"));
        break;
      }
      SubmitResult duplicate = *known;
      duplicate.duplicate = true;
      planned.result.submissions.push_back(duplicate);
      continue;
    }
    if (submission.new_concepts_size() > 0) {
      current = WithNewConcepts(current, submission);
    }
    changed = true;
    records.push_back(NewRecord(job.user_id, submission, ++sequence, now));
    records.back().set_decision_id(job.decision_id);
    SubmitResult stored{records.back().feedback_id(), sequence, false, content};
    stored_by_job[request_id] = stored;
    planned.result.submissions.push_back(stored);
  }
  if (!invalid.ok()) {
    queued.result = invalid;
    return absl::OkStatus();
  }
  // Concepts are only ever appended (or the whole vocabulary replaced), so
  // one with added concepts has more.
  const bool vocabulary_edited =
      job.replace_vocabulary.has_value() ||
      current.TotalConcepts() != user.vocabulary.TotalConcepts();
  if (vocabulary_edited) {
    // Checked here, against what is committed and what the batch's
    // earlier jobs added, so that concurrent additions cannot together
    // pass the limits each passed alone.
    if (absl::Status s = ValidateVocabulary(current, "vocabulary"); !s.ok()) {
      queued.result = InvalidField(
          job.add_concepts.empty() ? "new_concepts" : "definition",
          absl::StrCat("the user's vocabulary would exceed its limits (",
                       s.message(), ")"));
      return absl::OkStatus();
    }
  }
  // Accepted: its writes join the batch's, and later jobs see its effect.
  // A user's first change stores the vocabulary as their own.
  const bool vocabulary_changed =
      vocabulary_edited || (changed && !user.has_own_vocabulary);
  user.vocabulary = current;
  user.vocabulary_changed = user.vocabulary_changed || vocabulary_changed;
  user.has_own_vocabulary = user.has_own_vocabulary || vocabulary_changed;
  user.last_sequence = sequence;
  for (auto& [request_id, stored] : stored_by_job) {
    user.requests[request_id] = stored;
  }
  for (const v1::Feedback& record : records) {
    // A repeat of a client_request_id that got past the user's lock
    // inserts nothing (the unique constraint decides) and fails the
    // batch, whose retry then finds it.
    ASSIGN_OR_RETURN(
        SqlStatement * insert,
        writes.Add(
            "INSERT INTO feedback (feedback_id, user_id, client_request_id,"
            " sequence, record, received_unix_ms, decision_id)"
            " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)"
            " ON CONFLICT (user_id, client_request_id) DO NOTHING"
            " RETURNING 1"));
    (insert)
        ->Bind(1, record.feedback_id())
        .Bind(2, job.user_id)
        .Bind(3, record.client_request_id())
        .Bind(4, record.sequence())
        .BindBlob(5, record.SerializeAsString())
        .Bind(6, now)
        .Bind(7, job.decision_id);
    planned.inserts.push_back(insert);
  }
  if (changed) {
    // One generation per job, as each job is a change of its own.
    ASSIGN_OR_RETURN(SqlStatement * bump, writes.Add(kRetrainBumpSql));
    bump->Bind(1, job.user_id).Bind(2, now);
    planned.retrain_bump = bump;
  }
  if (job.prior_consent.has_value()) {
    ASSIGN_OR_RETURN(
        SqlStatement * consent,
        writes.Add(
            "INSERT INTO prior_consent (user_id, contribute, updated_unix_ms)"
            " VALUES (?1, ?2, ?3) ON CONFLICT (user_id) DO UPDATE SET"
            " contribute = excluded.contribute,"
            " updated_unix_ms = excluded.updated_unix_ms"));
    (consent)
        ->Bind(1, job.user_id)
        .Bind(2, static_cast<int64_t>(*job.prior_consent ? 1 : 0))
        .Bind(3, now);
  }
  planned.result.vocabulary = current;
  accepted.push_back(std::move(planned));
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
  if (absl::Status s = ReadBatchUsers(users); !s.ok()) return s;

  StatementList writes(*database_);
  std::vector<AcceptedJob> accepted;
  for (QueuedJob* queued : batch) {
    if (absl::Status s =
            PlanJob(*queued, users[queued->job.user_id], writes, accepted);
        !s.ok()) {
      return s;
    }
  }
  for (auto& [user_id, user] : users) {
    if (user.vocabulary_changed) {
      ASSIGN_OR_RETURN(
          SqlStatement * upsert,
          writes.Add("INSERT INTO users (user_id, vocabulary) VALUES (?1, ?2)"
                     " ON CONFLICT (user_id) DO UPDATE SET"
                     " vocabulary = excluded.vocabulary"));
      (upsert)
          ->Bind(1, user_id)
          .BindBlob(2, VocabularyToProto(user.vocabulary).SerializeAsString());
      // Dropped again if the batch fails (WriterLoop).
      if (!shared_database_) vocabularies_.Put(user_id, user.vocabulary);
    }
    if (user.last_sequence != user.stored_last_sequence) {
      ASSIGN_OR_RETURN(
          SqlStatement * upsert,
          writes.Add(
              "INSERT INTO feedback_sequences (user_id, last) VALUES (?1, ?2)"
              " ON CONFLICT (user_id) DO UPDATE SET last = excluded.last"));
      upsert->Bind(1, user_id).Bind(2, user.last_sequence);
    }
  }
  if (absl::Status s = writes.Run(); !s.ok()) return s;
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
      planned.result.retrain_generation = planned.retrain_bump->ColumnInt(0);
    }
    planned.queued->result = std::move(planned.result);
  }
  return absl::OkStatus();
}

}  // namespace taaco
