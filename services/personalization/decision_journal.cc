#include "services/personalization/decision_journal.h"

#include <algorithm>
#include <limits>
#include <tuple>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/metrics/metrics_registry.h"
#include "common/storage/sql_transaction.h"
#include "common/util/random_id.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "google/protobuf/util/time_util.h"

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

constexpr absl::string_view kDecisionIdPrefix = "dec_";

// Rows per INSERT statement (5 parameters each).
constexpr size_t kRowsPerInsert = 64;

// Where a decision sorts in a newest-first listing.
PagePosition PositionOf(const v1::Decision& decision) {
  return {TimeUtil::TimestampToMilliseconds(decision.decided_at()),
          decision.decision_id()};
}

bool Before(const PagePosition& a, const PagePosition& b) {
  return std::tie(a.unix_ms, a.id) < std::tie(b.unix_ms, b.id);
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
               .nice = options_.writer_nice,
               .spares = options_.max_batch},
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

bool DecisionJournal::Record(const std::string& user_id,
                             int64_t decided_unix_ms,
                             const std::string& caller_subject,
                             const v1::Task& task, const v1::WorldState& state,
                             v1::PredictResponse& answer) {
  // Refilled for each decision on this thread: a push hands back a written
  // entry's buffers in its place, so that a Predict allocates none.
  thread_local Entry entry;
  AssignTimeOrderedId(kDecisionIdPrefix, decided_unix_ms, entry.decision_id);
  entry.user_id.assign(user_id);
  entry.decided_unix_ms = decided_unix_ms;
  DecisionGroupCodec::SerializeRecord(entry.decision_id, decided_unix_ms,
                                      caller_subject, task, state, answer,
                                      entry.record);
  answer.set_decision_id(entry.decision_id);
  if (writer_.TryPush(entry)) return true;
  answer.clear_decision_id();
  Dropped("queue_full").Increment();
  return false;
}

void DecisionJournal::Flush() { writer_.Flush(); }

absl::Status DecisionJournal::InsertGroups(const std::vector<Entry>& batch) {
  // One user's decisions in push order, cut into groups.
  absl::flat_hash_map<absl::string_view, std::vector<const Entry*>> by_user;
  std::vector<absl::string_view> users;  // in order of first appearance
  for (const Entry& entry : batch) {
    std::vector<const Entry*>& entries = by_user[entry.user_id];
    if (entries.empty()) users.push_back(entry.user_id);
    entries.push_back(&entry);
  }
  struct Row {
    absl::string_view user_id;
    int64_t first_unix_ms = 0;
    int64_t last_unix_ms = 0;
    int64_t decisions = 0;
    std::string records;
  };
  std::vector<Row> rows;
  std::vector<absl::string_view> records;
  for (absl::string_view user : users) {
    const std::vector<const Entry*>& entries = by_user[user];
    for (size_t next = 0; next < entries.size();) {
      Row row;
      row.user_id = user;
      row.first_unix_ms = entries[next]->decided_unix_ms;
      row.last_unix_ms = entries[next]->decided_unix_ms;
      records.clear();
      size_t bytes = 0;
      while (next < entries.size() && row.decisions < kDecisionsPerGroup &&
             bytes < kGroupBytes) {
        const Entry& entry = *entries[next++];
        row.first_unix_ms = std::min(row.first_unix_ms, entry.decided_unix_ms);
        row.last_unix_ms = std::max(row.last_unix_ms, entry.decided_unix_ms);
        ++row.decisions;
        bytes += entry.record.size();
        records.push_back(entry.record);
      }
      RETURN_IF_ERROR(codec_.Encode(records, row.records));
      rows.push_back(std::move(row));
    }
  }

  // Many rows per statement: one parse (and, in PostgreSQL, one round trip
  // for them all) instead of one per row.
  ASSIGN_OR_RETURN(SqlTransaction transaction,
                   SqlTransaction::Begin(*database_));
  std::vector<SqlStatement> inserts;
  for (size_t first = 0; first < rows.size(); first += kRowsPerInsert) {
    const size_t count = std::min(kRowsPerInsert, rows.size() - first);
    std::string sql =
        "INSERT INTO decision_groups (user_id, first_unix_ms, last_unix_ms,"
        " decisions, records) VALUES ";
    for (size_t r = 0; r < count; ++r) {
      const size_t p = 5 * r;
      absl::StrAppend(&sql, r == 0 ? "" : ", ", "(?", p + 1, ", ?", p + 2,
                      ", ?", p + 3, ", ?", p + 4, ", ?", p + 5, ")");
    }
    ASSIGN_OR_RETURN(SqlStatement insert, database_->Prepare(sql));
    for (size_t r = 0; r < count; ++r) {
      const Row& row = rows[first + r];
      const int p = static_cast<int>(5 * r);
      insert.Bind(p + 1, row.user_id)
          .Bind(p + 2, row.first_unix_ms)
          .Bind(p + 3, row.last_unix_ms)
          .Bind(p + 4, row.decisions)
          .BindBlob(p + 5, row.records);
    }
    inserts.push_back(std::move(insert));
  }
  std::vector<SqlStatement*> pointers;
  for (SqlStatement& insert : inserts) pointers.push_back(&insert);
  RETURN_IF_ERROR(database_->RunPipelined(pointers));
  for (SqlStatement* insert : pointers) RETURN_IF_ERROR(insert->Run());
  return transaction.Commit();
}

void DecisionJournal::WriteBatch(std::vector<Entry>& batch) {
  absl::MutexLock lock(&mutex_);
  absl::Status status;
  for (int attempt = 0; attempt < kWriteAttempts; ++attempt) {
    if (attempt > 0) absl::SleepFor(absl::Milliseconds(100 << attempt));
    status = InsertGroups(batch);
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
  const size_t wanted = static_cast<size_t>(std::max(page_size, 1)) + 1;
  absl::MutexLock lock(&mutex_);
  // Groups newest first, a few per query; groups may overlap in time (one
  // per replica), so that a decision is certain to be among the newest
  // only once a group's newest decision is older than the page's last.
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare(
          "SELECT group_id, last_unix_ms, records FROM decision_groups"
          " WHERE user_id = ?1 AND last_unix_ms >= ?2 AND first_unix_ms < ?3"
          " AND first_unix_ms <= ?4 AND (last_unix_ms, group_id) < (?5, ?6)"
          " ORDER BY last_unix_ms DESC, group_id DESC LIMIT 16"));
  std::vector<v1::Decision> found;  // newest first, at most `wanted`
  auto newer = [](const v1::Decision& a, const v1::Decision& b) {
    return Before(PositionOf(b), PositionOf(a));
  };
  int64_t below_last = std::numeric_limits<int64_t>::max();
  int64_t below_group = std::numeric_limits<int64_t>::max();
  bool more_groups = true;
  while (more_groups) {
    select.Reset();
    select.Bind(1, user_id)
        .Bind(2, window.start_unix_ms)
        .Bind(3, window.end_unix_ms)
        .Bind(4, after.unix_ms)
        .Bind(5, below_last)
        .Bind(6, below_group);
    int groups = 0;
    bool complete = false;
    while (true) {
      ASSIGN_OR_RETURN(const bool row, select.Step());
      if (!row) break;
      ++groups;
      below_group = select.ColumnInt(0);
      below_last = select.ColumnInt(1);
      if (found.size() == wanted &&
          PositionOf(found.back()).unix_ms > below_last) {
        complete = true;  // nothing in this or older groups can be newer
        break;
      }
      ASSIGN_OR_RETURN(std::vector<v1::Decision> decisions,
                       codec_.Decode(select.ColumnBlob(2), user_id));
      for (v1::Decision& decision : decisions) {
        const PagePosition position = PositionOf(decision);
        if (position.unix_ms < window.start_unix_ms ||
            position.unix_ms >= window.end_unix_ms ||
            !Before(position, after)) {
          continue;
        }
        found.push_back(std::move(decision));
      }
      std::sort(found.begin(), found.end(), newer);
      if (found.size() > wanted) found.resize(wanted);
    }
    more_groups = !complete && groups == 16;
  }
  Page page;
  if (found.size() == wanted) {
    found.pop_back();
    page.next_page_token = PageToken(PositionOf(found.back()));
  }
  page.decisions = std::move(found);
  return page;
}

absl::StatusOr<v1::Decision> DecisionJournal::Get(
    const std::string& user_id, const std::string& decision_id) {
  const absl::Status not_found = absl::NotFoundError(
      "decision_id: no such decision of this user (decisions are kept for "
      "the journal's retention)");
  const std::optional<int64_t> unix_ms =
      TimeOfOrderedId(kDecisionIdPrefix, decision_id);
  if (!unix_ms.has_value()) return not_found;
  absl::MutexLock lock(&mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      database_->Prepare("SELECT records FROM decision_groups"
                         " WHERE user_id = ?1 AND last_unix_ms >= ?2"
                         " AND first_unix_ms <= ?2"));
  select.Bind(1, user_id).Bind(2, *unix_ms);
  while (true) {
    ASSIGN_OR_RETURN(const bool row, select.Step());
    if (!row) break;
    ASSIGN_OR_RETURN(std::vector<v1::Decision> decisions,
                     codec_.Decode(select.ColumnBlob(0), user_id));
    for (v1::Decision& decision : decisions) {
      if (decision.decision_id() == decision_id) return std::move(decision);
    }
  }
  return not_found;
}

absl::StatusOr<int> DecisionJournal::DeleteUser(const std::string& user_id) {
  // Decisions still queued are written first, so that they go too.
  writer_.Flush();
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  absl::Status status = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(SqlTransaction transaction,
                     SqlTransaction::Begin(*database_));
    ASSIGN_OR_RETURN(SqlStatement remove,
                     database_->Prepare("DELETE FROM decision_groups"
                                        " WHERE user_id = ?1"
                                        " RETURNING decisions"));
    remove.Bind(1, user_id);
    while (true) {
      ASSIGN_OR_RETURN(const bool row, remove.Step());
      if (!row) break;
      deleted += static_cast<int>(remove.ColumnInt(0));
    }
    RETURN_IF_ERROR(transaction.Commit());
    return database_->ScrubDeletedRows();
  }();
  database_->ReportWrite(status);
  RETURN_IF_ERROR(status);
  written_users_.erase(user_id);
  return deleted;
}

absl::Status DecisionJournal::TrimGroup(const std::string& user_id,
                                        int64_t group_id, int keep) {
  ASSIGN_OR_RETURN(SqlStatement select,
                   database_->Prepare("SELECT records FROM decision_groups"
                                      " WHERE group_id = ?1"));
  select.Bind(1, group_id);
  ASSIGN_OR_RETURN(const bool row, select.Step());
  if (!row) return absl::OkStatus();  // gone meanwhile
  ASSIGN_OR_RETURN(std::vector<v1::Decision> decisions,
                   codec_.Decode(select.ColumnBlob(0), user_id));
  RETURN_IF_ERROR(select.Run());
  std::sort(decisions.begin(), decisions.end(),
            [](const v1::Decision& a, const v1::Decision& b) {
              return Before(PositionOf(a), PositionOf(b));
            });
  decisions.erase(decisions.begin(),
                  decisions.end() - std::min<size_t>(keep, decisions.size()));
  if (decisions.empty()) {
    return absl::DataLossError("a stored decision group holds no decisions");
  }
  const int64_t first_unix_ms = PositionOf(decisions.front()).unix_ms;
  std::vector<std::string> kept;
  for (v1::Decision& decision : decisions) {
    kept.push_back(DecisionGroupCodec::RecordOf(std::move(decision)));
  }
  std::string records;
  RETURN_IF_ERROR(codec_.Encode(
      std::vector<absl::string_view>(kept.begin(), kept.end()), records));
  ASSIGN_OR_RETURN(
      SqlStatement update,
      database_->Prepare("UPDATE decision_groups SET first_unix_ms = ?2,"
                         " decisions = ?3, records = ?4 WHERE group_id = ?1"));
  return update.Bind(1, group_id)
      .Bind(2, first_unix_ms)
      .Bind(3, static_cast<int64_t>(kept.size()))
      .BindBlob(4, records)
      .Run();
}

absl::StatusOr<int> DecisionJournal::DeleteOverCap(const std::string& user_id,
                                                   int budget) {
  ASSIGN_OR_RETURN(SqlStatement total,
                   database_->Prepare("SELECT COALESCE(SUM(decisions), 0)"
                                      " FROM decision_groups"
                                      " WHERE user_id = ?1"));
  total.Bind(1, user_id);
  ASSIGN_OR_RETURN(const bool summed, total.Step());
  if (!summed || total.ColumnInt(0) <= options_.per_user_cap) return 0;
  total.Reset();
  // Newest first: the groups within the cap, then the one it falls in (to
  // trim), then the ones past it (to delete).
  ASSIGN_OR_RETURN(SqlStatement groups,
                   database_->Prepare("SELECT group_id, decisions"
                                      " FROM decision_groups"
                                      " WHERE user_id = ?1"
                                      " ORDER BY last_unix_ms DESC,"
                                      " group_id DESC"));
  groups.Bind(1, user_id);
  struct Over {
    int64_t group_id;
    int decisions;
    int excess;  // how many of them are past the cap
  };
  std::vector<Over> over;
  int64_t kept = 0;
  while (true) {
    ASSIGN_OR_RETURN(const bool row, groups.Step());
    if (!row) break;
    const int decisions = static_cast<int>(groups.ColumnInt(1));
    const int64_t room = std::max<int64_t>(options_.per_user_cap - kept, 0);
    if (decisions > room) {
      over.push_back(
          {groups.ColumnInt(0), decisions, decisions - static_cast<int>(room)});
    }
    kept += std::min<int64_t>(decisions, room);
  }
  // Oldest first, within the budget.
  ASSIGN_OR_RETURN(SqlStatement remove,
                   database_->Prepare("DELETE FROM decision_groups"
                                      " WHERE group_id = ?1"));
  int deleted = 0;
  for (auto it = over.rbegin(); it != over.rend() && deleted < budget; ++it) {
    const int take = std::min(it->excess, budget - deleted);
    if (take == it->decisions) {
      remove.Reset();
      RETURN_IF_ERROR(remove.Bind(1, it->group_id).Run());
    } else {
      RETURN_IF_ERROR(TrimGroup(user_id, it->group_id, it->decisions - take));
    }
    deleted += take;
  }
  return deleted;
}

absl::StatusOr<int> DecisionJournal::ExpireOnce() {
  const int64_t cutoff = absl::ToUnixMillis(absl::Now() - options_.retention);
  absl::MutexLock lock(&mutex_);
  int deleted = 0;
  absl::Status status = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(SqlTransaction transaction,
                     SqlTransaction::Begin(*database_));
    ASSIGN_OR_RETURN(
        SqlStatement expired,
        database_->Prepare("SELECT group_id, decisions FROM decision_groups"
                           " WHERE last_unix_ms < ?1"
                           " ORDER BY last_unix_ms LIMIT ?2"));
    expired.Bind(1, cutoff).Bind(2,
                                 static_cast<int64_t>(options_.expiry_batch));
    std::vector<int64_t> expired_groups;
    while (true) {
      ASSIGN_OR_RETURN(const bool row, expired.Step());
      if (!row) break;
      const int decisions = static_cast<int>(expired.ColumnInt(1));
      // A group larger than a whole pass still goes, alone.
      if (deleted > 0 && deleted + decisions > options_.expiry_batch) break;
      expired_groups.push_back(expired.ColumnInt(0));
      deleted += decisions;
    }
    expired.Reset();
    ASSIGN_OR_RETURN(SqlStatement remove,
                     database_->Prepare("DELETE FROM decision_groups"
                                        " WHERE group_id = ?1"));
    for (const int64_t group_id : expired_groups) {
      remove.Reset();
      RETURN_IF_ERROR(remove.Bind(1, group_id).Run());
    }
    if (tracking_overflowed_) {
      // Too many users to track one by one: find those over the cap.
      ASSIGN_OR_RETURN(
          SqlStatement over,
          database_->Prepare("SELECT user_id FROM decision_groups"
                             " GROUP BY user_id HAVING SUM(decisions) > ?1"
                             " LIMIT ?2"));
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
    return transaction.Commit();
  }();
  database_->ReportWrite(status);
  RETURN_IF_ERROR(status);
  return deleted;
}

}  // namespace taaco
