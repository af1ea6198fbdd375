#ifndef TAACO_SERVICES_PERSONALIZATION_DECISION_JOURNAL_H_
#define TAACO_SERVICES_PERSONALIZATION_DECISION_JOURNAL_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/storage/sql_database.h"
#include "common/storage/time_ordered_page.h"
#include "common/util/bounded_batch_writer.h"
#include "common/util/periodic_task.h"
#include "services/personalization/decision_group_codec.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {

// What the robots were told: every answered Predict as a v1::Decision, in
// personalization's database (the models' SQLite file, or PostgreSQL shared
// by the replicas, so that any replica lists what another recorded).
// Recording never slows or fails a Predict: decisions are queued (bounded)
// and written in batches by a thread of their own; one that finds the
// queue full is dropped and counted (taaco_decisions_dropped_total), and
// its Predict answers without a decision_id. A recorded decision is
// readable within the writer's linger and a batch's write (some 300 ms);
// its commit does not wait for the disk (a power failure may take the
// last moments' decisions, never feedback).
//
// A batch is stored as one row per user and up to kDecisionsPerGroup of
// that user's decisions (storage::DecisionGroup, zstd-compressed): at
// Predict rates, a row and an index entry per decision cost the writer
// more than the two cores answering can spare. A decision is found by its
// user and the time in its id (TimeOrderedId), which falls within its
// group's first and last times.
//
// Kept for the retention (a group goes when its newest decision is older)
// and at most per_user_cap per user (oldest dropped first, a group trimmed
// where the cap falls), enforced in the background a bounded number of
// decisions per pass. Thread-safe.
class DecisionJournal {
 public:
  struct Options {
    absl::Duration retention = absl::Hours(24 * 30);
    int per_user_cap = 10000;
    size_t queue_capacity = 16384;
    absl::Duration expiry_interval = absl::Minutes(1);
    int expiry_batch = 5000;  // decisions deleted per pass at most
    // How long the writer waits to fill a batch of up to max_batch: the
    // delay before a decision is readable, traded for larger transactions
    // and larger groups (each touches a page of the per-user index).
    absl::Duration linger = absl::Seconds(1);
    size_t max_batch = 8192;
    // The writer thread's nice value over the service's: Predicts come
    // first when the CPU is short (the writer then writes in what they
    // leave, and if that is too little the queue fills and decisions are
    // dropped and counted, never Predicts slowed).
    int writer_nice = 19;
  };
  // A group holds at most this many decisions, and closes once its
  // serialized decisions reach kGroupBytes: bounded rows, bounded reads.
  static constexpr int kDecisionsPerGroup = 64;
  static constexpr size_t kGroupBytes = 256 * 1024;

  // `database`: a connection of the journal's own to personalization's
  // database, its schema migrated (ModelStore::Schema()).
  DecisionJournal(std::unique_ptr<SqlDatabase> database, Options options);
  ~DecisionJournal();

  // Queues the decision answered at `decided_unix_ms` and gives `answer`
  // its new decision_id; false, and no decision_id, if the queue was full
  // (dropped and counted).
  bool Record(const std::string& user_id, int64_t decided_unix_ms,
              const std::string& caller_subject, const v1::Task& task,
              const v1::WorldState& state, v1::PredictResponse& answer);
  // Waits until every decision queued so far is written.
  void Flush();

  struct Page {
    std::vector<v1::Decision> decisions;  // newest first
    std::string next_page_token;          // empty on the last page
  };
  absl::StatusOr<Page> List(const std::string& user_id,
                            const TimeWindow& window, int page_size,
                            const std::string& page_token);
  // NOT_FOUND, the same for an id of another user as for none.
  absl::StatusOr<v1::Decision> Get(const std::string& user_id,
                                   const std::string& decision_id);
  // Every decision of the user, queued ones included, overwritten in the
  // file and its log; returns how many were stored.
  absl::StatusOr<int> DeleteUser(const std::string& user_id);

  // One pass of retention: decisions older than the retention, then users
  // written since the last pass that are over the cap; at most
  // expiry_batch decisions (or one group, if a group holds more). Returns
  // how many were deleted.
  absl::StatusOr<int> ExpireOnce();

  size_t queued() const { return writer_.queued(); }

 private:
  // One decision as queued: its columns and its record (the v1::Decision
  // without user_id, serialized where the answer was given). Entries come
  // back from the writer as spares, so that a Predict refills buffers
  // instead of allocating ones the writer thread would free.
  struct Entry {
    std::string decision_id;
    std::string user_id;
    int64_t decided_unix_ms = 0;
    std::string record;
  };

  void WriteBatch(std::vector<Entry>& batch);
  absl::Status InsertGroups(const std::vector<Entry>& batch)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  absl::StatusOr<int> DeleteOverCap(const std::string& user_id, int budget)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Keeps the newest `keep` decisions of a stored group.
  absl::Status TrimGroup(const std::string& user_id, int64_t group_id, int keep)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  const Options options_;
  absl::Mutex mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(mutex_);
  DecisionGroupCodec codec_ ABSL_GUARDED_BY(mutex_);
  // Users written since the last expiry pass (bounded: past the bound, a
  // pass finds the users over the cap with one query instead).
  static constexpr size_t kTrackedUsers = 10000;
  absl::flat_hash_set<std::string> written_users_ ABSL_GUARDED_BY(mutex_);
  bool tracking_overflowed_ ABSL_GUARDED_BY(mutex_) = false;
  // After the database: stopped (and drained) before it closes.
  BoundedBatchWriter<Entry> writer_;
  std::unique_ptr<PeriodicTask> expiry_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_DECISION_JOURNAL_H_
