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
#include "taaco/v1/personalization.pb.h"

namespace taaco {

// What the robots were told: every answered Predict as a v1::Decision, in
// personalization's database (the models' SQLite file, or PostgreSQL shared
// by the replicas, so that any replica lists what another recorded).
// Recording never slows or fails a Predict: decisions are queued (bounded)
// and written in batches by a thread of their own; one that finds the
// queue full is dropped and counted (taaco_decisions_dropped_total), and
// its Predict answers without a decision_id. A recorded decision is
// readable within a batch's write, typically milliseconds. Kept for the
// retention and at most per_user_cap per user (oldest dropped first),
// enforced in the background a bounded number of rows per pass.
// Thread-safe.
class DecisionJournal {
 public:
  struct Options {
    absl::Duration retention = absl::Hours(24 * 30);
    int per_user_cap = 10000;
    size_t queue_capacity = 8192;
    absl::Duration expiry_interval = absl::Minutes(1);
    int expiry_batch = 5000;  // rows deleted per pass at most
  };

  // `database`: a connection of the journal's own to personalization's
  // database, its schema migrated (ModelStore::Schema()).
  DecisionJournal(std::unique_ptr<SqlDatabase> database, Options options);
  ~DecisionJournal();

  // Queues `decision` (its decision_id, user_id and decided_at set); false
  // (counted as dropped) if the queue is full.
  bool Record(v1::Decision& decision);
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
  // expiry_batch rows. Returns how many were deleted.
  absl::StatusOr<int> ExpireOnce();

  size_t queued() const { return writer_.queued(); }

 private:
  void WriteBatch(std::vector<v1::Decision>& batch);
  absl::StatusOr<int> DeleteOverCap(const std::string& user_id, int budget)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  const Options options_;
  absl::Mutex mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(mutex_);
  // Users written since the last expiry pass (bounded: past the bound, a
  // pass finds the users over the cap with one query instead).
  static constexpr size_t kTrackedUsers = 10000;
  absl::flat_hash_set<std::string> written_users_ ABSL_GUARDED_BY(mutex_);
  bool tracking_overflowed_ ABSL_GUARDED_BY(mutex_) = false;
  // After the database: stopped (and drained) before it closes.
  BoundedBatchWriter<v1::Decision> writer_;
  std::unique_ptr<PeriodicTask> expiry_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_DECISION_JOURNAL_H_
