#include "services/personalization/decision_journal.h"

#include "absl/strings/str_cat.h"
#include "common/metrics/metrics_registry.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/time_util.h"
#include "google/protobuf/wire_format_lite.h"

namespace taaco {
namespace {

using google::protobuf::util::TimeUtil;

prometheus::Counter& DroppedCounter(const char* reason) {
  return metrics::Counter(
      "taaco_decisions_dropped_total",
      "Decisions not recorded, by reason: queue_full (Predict answered "
      "without a decision_id) or write_failed (the engine refused the batch)",
      {{"reason", reason}});
}

// Looked up once: a full queue refuses Predict after Predict.
prometheus::Counter& Dropped(const char* reason) {
  static prometheus::Counter& queue_full = DroppedCounter("queue_full");
  static prometheus::Counter& write_failed = DroppedCounter("write_failed");
  return std::string_view(reason) == "queue_full" ? queue_full : write_failed;
}

prometheus::Counter& Recorded() {
  static prometheus::Counter& counter =
      metrics::Counter("taaco_decisions_recorded_total",
                       "Decisions written to the decision journal");
  return counter;
}

// Rows per INSERT statement (4 parameters each).
constexpr size_t kRowsPerInsert = 64;

// A submessage field of v1::Decision, as the wire format writes it.
void WriteMessageField(int field, const google::protobuf::MessageLite& message,
                       google::protobuf::io::CodedOutputStream& out) {
  out.WriteTag(google::protobuf::internal::WireFormatLite::MakeTag(
      field,
      google::protobuf::internal::WireFormatLite::WIRETYPE_LENGTH_DELIMITED));
  out.WriteVarint32(static_cast<uint32_t>(message.ByteSizeLong()));
  message.SerializeWithCachedSizes(&out);
}

// A stored record with its columns put back; false if it does not parse.
bool ParseStoredRecord(const std::string& blob, const std::string& decision_id,
                       const std::string& user_id, v1::Decision& decision) {
  if (!decision.ParseFromString(blob)) return false;
  decision.set_decision_id(decision_id);
  decision.set_user_id(user_id);
  decision.mutable_answer()->set_decision_id(decision_id);
  return true;
}

// A batch the engine refused is tried again this many times, a moment
// apart, before its decisions are dropped.
constexpr int kWriteAttempts = 3;

}  // namespace

DecisionJournal::DecisionJournal(std::unique_ptr<SqlDatabase> database,
                                 Options options)
    : options_(options),
      database_(std::move(database)),
      writer_({.capacity = options_.queue_capacity,
               .max_batch = options_.max_batch,
               .linger = options_.linger,
               .nice = options_.writer_nice},
              [this](std::vector<Entry>& batch) { WriteBatch(batch); }) {
  {
    // A decision is a record of an answer already given, not acknowledged
    // data: the last moments' may go with a power failure, and commits
    // need not wait for the disk at Predict rates.
    absl::MutexLock lock(&mutex_);
    if (absl::Status s = database_->RelaxCommitDurability(); !s.ok()) {
      Log(LogLevel::kWarning, "decision_journal_durability",
          {{"error", std::string(s.message())}});
    }
  }
  expiry_ = std::make_unique<PeriodicTask>(options_.expiry_interval, [this] {
    if (absl::StatusOr<int> expired = ExpireOnce(); !expired.ok()) {
      Log(LogLevel::kWarning, "decision_expiry_failed",
          {{"error", std::string(expired.status().message())}});
    }
  });
}

DecisionJournal::~DecisionJournal() = default;

std::string DecisionJournal::SerializeRecord(
    int64_t decided_unix_ms, const std::string& caller_subject,
    const v1::Task& task, const v1::WorldState& state,
    const v1::PredictResponse& answer) {
  // Field numbers of v1::Decision, in order; decision_id (1) and user_id
  // (2) are columns, and the answer carries no decision_id yet.
  const google::protobuf::Timestamp decided_at =
      TimeUtil::MillisecondsToTimestamp(decided_unix_ms);
  std::string record;
  {
    google::protobuf::io::StringOutputStream stream(&record);
    google::protobuf::io::CodedOutputStream out(&stream);
    WriteMessageField(v1::Decision::kDecidedAtFieldNumber, decided_at, out);
    if (!caller_subject.empty()) {
      out.WriteTag(google::protobuf::internal::WireFormatLite::MakeTag(
          v1::Decision::kCallerSubjectFieldNumber,
          google::protobuf::internal::WireFormatLite::
              WIRETYPE_LENGTH_DELIMITED));
      out.WriteVarint32(static_cast<uint32_t>(caller_subject.size()));
      out.WriteString(caller_subject);
    }
    WriteMessageField(v1::Decision::kTaskFieldNumber, task, out);
    WriteMessageField(v1::Decision::kStateFieldNumber, state, out);
    WriteMessageField(v1::Decision::kAnswerFieldNumber, answer, out);
  }
  return record;
}

bool DecisionJournal::Record(Entry& entry) {
  if (writer_.TryPush(entry)) return true;
  Dropped("queue_full").Increment();
  return false;
}

void DecisionJournal::Flush() { writer_.Flush(); }

void DecisionJournal::WriteBatch(std::vector<Entry>& batch) {
  absl::MutexLock lock(&mutex_);
  absl::Status status;
  for (int attempt = 0; attempt < kWriteAttempts; ++attempt) {
    if (attempt > 0) absl::SleepFor(absl::Milliseconds(100 << attempt));
    status = [&]() -> absl::Status {
      RETURN_IF_ERROR(database_->Begin());
      // Many rows per statement: one parse (and, in PostgreSQL, one round
      // trip for them all) instead of one per row.
      std::vector<SqlStatement> inserts;
      for (size_t first = 0; first < batch.size(); first += kRowsPerInsert) {
        const size_t rows = std::min(kRowsPerInsert, batch.size() - first);
        std::string sql =
            "INSERT INTO decisions (decision_id, user_id, decided_unix_ms,"
            " record) VALUES ";
        for (size_t r = 0; r < rows; ++r) {
          absl::StrAppend(&sql, r == 0 ? "" : ", ", "(?", 4 * r + 1, ", ?",
                          4 * r + 2, ", ?", 4 * r + 3, ", ?", 4 * r + 4, ")");
        }
        ASSIGN_OR_RETURN(SqlStatement insert, database_->Prepare(sql));
        for (size_t r = 0; r < rows; ++r) {
          const Entry& entry = batch[first + r];
          const int column = static_cast<int>(4 * r);
          insert.Bind(column + 1, entry.decision_id)
              .Bind(column + 2, entry.user_id)
              .Bind(column + 3, entry.decided_unix_ms)
              .BindBlob(column + 4, entry.record);
        }
        inserts.push_back(std::move(insert));
      }
      std::vector<SqlStatement*> pointers;
      for (SqlStatement& insert : inserts) pointers.push_back(&insert);
      RETURN_IF_ERROR(database_->RunPipelined(pointers));
      for (SqlStatement* insert : pointers) RETURN_IF_ERROR(insert->Run());
      return database_->Commit();
    }();
    if (!status.ok() && database_->InTransaction()) database_->Rollback();
    database_->ReportWrite(status);
    if (status.ok()) break;
  }
  if (!status.ok()) {
    Log(LogLevel::kError, "decisions_not_recorded",
        {{"decisions", std::to_string(batch.size())},
         {"error", std::string(status.message())}});
    Dropped("write_failed").Increment(static_cast<double>(batch.size()));
    return;
  }
  Recorded().Increment(static_cast<double>(batch.size()));
  for (const Entry& entry : batch) {
    if (written_users_.size() >= kTrackedUsers) {
      tracking_overflowed_ = true;
      break;
    }
    written_users_.insert(entry.user_id);
  }
}

absl::StatusOr<DecisionJournal::Page> DecisionJournal::List(
    const std::string& user_id, const TimeWindow& window, int page_size,
    const std::string& page_token) {
  PagePosition after;
  if (!page_token.empty()) {
    ASSIGN_OR_RETURN(after, ParsePageToken(page_token));
  }
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT decision_id, decided_unix_ms, record FROM decisions"
          " WHERE user_id = ?1 AND decided_unix_ms >= ?2"
          " AND decided_unix_ms < ?3"
          " AND (decided_unix_ms, decision_id) < (?4, ?5)"
          " ORDER BY decided_unix_ms DESC, decision_id DESC LIMIT ?6"));
  select.Bind(1, user_id)
      .Bind(2, window.start_unix_ms)
      .Bind(3, window.end_unix_ms)
      .Bind(4, after.unix_ms)
      .Bind(5, after.id)
      .Bind(6, static_cast<int64_t>(page_size) + 1);
  Page page;
  PagePosition last;
  while (true) {
    ASSIGN_OR_RETURN(const bool row, select.Step());
    if (!row) break;
    if (static_cast<int>(page.decisions.size()) == page_size) {
      page.next_page_token = PageToken(last);
      break;
    }
    v1::Decision decision;
    if (!ParseStoredRecord(select.ColumnBlob(2), select.ColumnText(0), user_id,
                           decision)) {
      return absl::DataLossError(absl::StrCat(
          "decision ", select.ColumnText(0), " is corrupt and cannot be read"));
    }
    last = {select.ColumnInt(1), select.ColumnText(0)};
    page.decisions.push_back(std::move(decision));
  }
  return page;
}

absl::StatusOr<v1::Decision> DecisionJournal::Get(
    const std::string& user_id, const std::string& decision_id) {
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare("SELECT record FROM decisions"
                         " WHERE decision_id = ?1 AND user_id = ?2"));
  select.Bind(1, decision_id).Bind(2, user_id);
  ASSIGN_OR_RETURN(const bool row, select.Step());
  if (!row) {
    return absl::NotFoundError(
        "decision_id: no such decision of this user (decisions are kept for "
        "the journal's retention)");
  }
  v1::Decision decision;
  if (!ParseStoredRecord(select.ColumnBlob(0), decision_id, user_id,
                         decision)) {
    return absl::DataLossError(absl::StrCat("decision ", decision_id,
                                            " is corrupt and cannot be read"));
  }
  return decision;
}

absl::StatusOr<int> DecisionJournal::DeleteUser(const std::string& user_id) {
  // Decisions still queued are written first, so that they go too.
  writer_.Flush();
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  absl::Status status = [&]() -> absl::Status {
    RETURN_IF_ERROR(database_->Begin());
    ASSIGN_OR_RETURN(
        SqlStatement remove,
        database_->Prepare(
            "DELETE FROM decisions WHERE user_id = ?1 RETURNING decision_id"));
    ASSIGN_OR_RETURN(deleted, remove.Bind(1, user_id).CountRows());
    RETURN_IF_ERROR(database_->Commit());
    return database_->ScrubDeletedRows();
  }();
  if (!status.ok() && database_->InTransaction()) database_->Rollback();
  database_->ReportWrite(status);
  RETURN_IF_ERROR(status);
  written_users_.erase(user_id);
  return deleted;
}

absl::StatusOr<int> DecisionJournal::DeleteOverCap(const std::string& user_id,
                                                   int budget) {
  // The newest decision past the cap: it and everything older go.
  ASSIGN_OR_RETURN(
      SqlStatement boundary,
      database_->Prepare("SELECT decided_unix_ms, decision_id FROM decisions"
                         " WHERE user_id = ?1"
                         " ORDER BY decided_unix_ms DESC, decision_id DESC"
                         " LIMIT 1 OFFSET ?2"));
  boundary.Bind(1, user_id)
      .Bind(2, static_cast<int64_t>(options_.per_user_cap));
  ASSIGN_OR_RETURN(const bool over, boundary.Step());
  if (!over) return 0;
  const int64_t unix_ms = boundary.ColumnInt(0);
  const std::string decision_id = boundary.ColumnText(1);
  RETURN_IF_ERROR(boundary.Run());
  ASSIGN_OR_RETURN(
      SqlStatement remove,
      database_->Prepare("DELETE FROM decisions WHERE decision_id IN ("
                         " SELECT decision_id FROM decisions WHERE user_id = ?1"
                         " AND (decided_unix_ms, decision_id) <= (?2, ?3)"
                         " ORDER BY decided_unix_ms, decision_id LIMIT ?4)"
                         " RETURNING decision_id"));
  return remove.Bind(1, user_id)
      .Bind(2, unix_ms)
      .Bind(3, decision_id)
      .Bind(4, static_cast<int64_t>(budget))
      .CountRows();
}

absl::StatusOr<int> DecisionJournal::ExpireOnce() {
  const int64_t cutoff = absl::ToUnixMillis(absl::Now() - options_.retention);
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  absl::Status status = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(
        SqlStatement expire,
        database_->Prepare("DELETE FROM decisions WHERE decision_id IN ("
                           " SELECT decision_id FROM decisions"
                           " WHERE decided_unix_ms < ?1"
                           " ORDER BY decided_unix_ms LIMIT ?2)"
                           " RETURNING decision_id"));
    ASSIGN_OR_RETURN(deleted,
                     expire.Bind(1, cutoff)
                         .Bind(2, static_cast<int64_t>(options_.expiry_batch))
                         .CountRows());
    if (tracking_overflowed_) {
      // Too many users to track one by one: find those over the cap.
      ASSIGN_OR_RETURN(
          SqlStatement over,
          database_->Prepare("SELECT user_id FROM decisions GROUP BY user_id"
                             " HAVING COUNT(*) > ?1 LIMIT ?2"));
      over.Bind(1, static_cast<int64_t>(options_.per_user_cap))
          .Bind(2, static_cast<int64_t>(kTrackedUsers));
      written_users_.clear();
      while (true) {
        ASSIGN_OR_RETURN(const bool row, over.Step());
        if (!row) break;
        written_users_.insert(over.ColumnText(0));
      }
      tracking_overflowed_ = false;
    }
    while (!written_users_.empty() && deleted < options_.expiry_batch) {
      const std::string user_id = *written_users_.begin();
      ASSIGN_OR_RETURN(const int removed,
                       DeleteOverCap(user_id, options_.expiry_batch - deleted));
      deleted += removed;
      // A user with more to remove than this pass allowed stays listed.
      if (deleted < options_.expiry_batch) written_users_.erase(user_id);
    }
    return absl::OkStatus();
  }();
  database_->ReportWrite(status);
  RETURN_IF_ERROR(status);
  return deleted;
}

}  // namespace taaco
