#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/core/domain/task_types.h"
#include "common/storage/sql_database.h"
#include "common/util/lru_map.h"
#include "services/feedback_ingest/feedback_batch_plan.h"
#include "taaco/v1/feedback_ingest.pb.h"

namespace taaco {

// Durable feedback, vocabularies, consent to the population prior and the
// retrain outbox of feedback-ingest, in an SQLite file (one process) or a
// PostgreSQL database (any number of replicas). Writes are group-committed:
// concurrent submissions are collected by one writer thread into a single
// transaction, and each caller returns only after that commit, so an
// acknowledged submission is durable and a thousand submissions a second
// cost a few fsyncs, not a thousand. A batch is two exchanges with the
// database before its commit, whatever its size: everything it reads, then
// everything it writes (PostgreSQL's pipeline mode). Replicas sharing
// PostgreSQL take turns per user (an advisory lock) and recognise a
// repeated client_request_id by the unique constraint. Thread-safe.
class FeedbackStore {
 public:
  // `spec`: an SQLite file, or a postgresql:// URL (OpenSqlDatabase).
  static absl::StatusOr<std::unique_ptr<FeedbackStore>> Open(
      const std::string& spec, Vocabulary factory_vocabulary);
  // feedback-ingest's schema: feedback and the rest, the audit log (which
  // opens a connection of its own with it).
  static const SqlMigrations& Schema();
  ~FeedbackStore();

  // Called (once per record) when a stored record cannot be read, e.g. for
  // health; set before the store is used.
  void set_on_corrupt_record(std::function<void()> on_corrupt) {
    on_corrupt_record_ = std::move(on_corrupt);
  }
  // Called with false when a write fails in the engine (a full disk, a lost
  // server) and with true when one succeeds again; set before the store is
  // used.
  void set_on_writable(std::function<void(bool)> on_writable);

  using SubmitResult = StoredSubmission;
  using WriteJob = FeedbackWriteJob;
  using WriteResult = FeedbackWriteResult;
  // Blocks until the job is committed (or failed; then nothing of it is).
  absl::StatusOr<WriteResult> Write(WriteJob job);

  // The records correcting each of `decision_ids`, oldest first per
  // decision.
  absl::StatusOr<std::vector<v1::Correction>> ListCorrections(
      const std::string& user_id, const std::vector<std::string>& decision_ids);

  // The user's vocabulary: their own, or the factory default.
  absl::StatusOr<Vocabulary> GetVocabulary(const std::string& user_id);

  // Feedback oldest first, after sequence `after`, at most `limit`.
  absl::StatusOr<std::vector<v1::Feedback>> List(const std::string& user_id,
                                                 int64_t after, int limit);
  absl::StatusOr<v1::Feedback> Get(const std::string& user_id,
                                   const std::string& feedback_id);
  // NOT_FOUND if absent. Queues a retrain; returns its generation.
  absl::StatusOr<int64_t> Delete(const std::string& user_id,
                                 const std::string& feedback_id);
  struct DeletedUser {
    int feedback_deleted = 0;
    int64_t retrain_generation = 0;
  };
  // Feedback and vocabulary, overwritten in the file and its log; queues
  // a retrain (which removes the model) until FinishUserDeletion.
  absl::StatusOr<DeletedUser> DeleteUser(const std::string& user_id);
  // Once the model is gone too: clears that retrain, the last row naming
  // the user, from the file and its log.
  absl::Status FinishUserDeletion(const std::string& user_id,
                                  int64_t generation);

  // A user's consent to contribute to the population prior; never set:
  // false, updated_unix_ms 0.
  struct PriorConsent {
    bool contribute = false;
    int64_t updated_unix_ms = 0;
  };
  absl::StatusOr<PriorConsent> GetPriorConsent(const std::string& user_id);
  // Consenting users with ids after `after`, in id order, at most `limit`.
  absl::StatusOr<std::vector<std::string>> ListPriorContributors(
      const std::string& after, int limit);

  // The outbox: users whose model must be retrained, with a generation that
  // grows with every change, so a retrain that started before a change does
  // not clear the entry the change made.
  struct PendingRetrain {
    std::string user_id;
    int64_t generation = 0;
  };
  absl::StatusOr<std::vector<PendingRetrain>> PendingRetrains();
  // How many users the outbox holds.
  absl::StatusOr<int64_t> CountPendingRetrains();
  absl::Status CompleteRetrain(const std::string& user_id, int64_t generation);

  // Claims the user's pending retrain for this process until ReleaseRetrain
  // or the process's end, so that replicas sharing PostgreSQL send each
  // retrain once: there the claim is a connection-level advisory lock, which a
  // replica that dies gives up with its connection. (With SQLite there is
  // one process and a claim always succeeds.) `claimed` false: another
  // replica holds it. `generation`: what the outbox holds; none if nothing
  // is pending any more.
  struct RetrainClaim {
    bool claimed = false;
    std::optional<int64_t> generation;
  };
  absl::StatusOr<RetrainClaim> ClaimRetrain(const std::string& user_id);
  absl::Status ReleaseRetrain(const std::string& user_id);

 private:
  absl::StatusOr<DeletedUser> DeleteUserRowsInTransaction(
      const std::string& user_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  absl::StatusOr<DeletedUser> DeleteUserRows(const std::string& user_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  struct QueuedJob {
    WriteJob job;
    absl::StatusOr<WriteResult> result = absl::UnknownError("pending");
    absl::Notification done;
  };
  FeedbackStore(std::unique_ptr<SqlDatabase> database, Vocabulary factory)
      : database_(std::move(database)),
        shared_database_(database_->shared()),
        factory_vocabulary_(std::move(factory)) {}
  // At most this many jobs share a transaction.
  static constexpr size_t kMaxBatchJobs = 512;
  void WriterLoop();
  // Inside the writer's transaction: sets each job's result (its own
  // failure, or what it stored); an error fails the whole batch.
  absl::Status ApplyBatch(const std::vector<QueuedJob*>& batch)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  // What a batch knows of one user, a job it accepted, and the statements
  // it sends together (feedback_store_writer.cc).
  struct BatchUser;
  struct AcceptedJob;
  class StatementList;
  // Takes the users' locks and reads their vocabularies, numbering and the
  // client_request_ids their jobs name, in one exchange.
  absl::Status ReadBatchUsers(std::map<std::string, BatchUser>& users)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  // Adds the statements storing an accepted job to `writes`.
  absl::Status AddJobWrites(const WriteJob& job, int64_t now_ms,
                            AcceptedJob& accepted, StatementList& writes)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  absl::StatusOr<Vocabulary> LoadVocabulary(const std::string& user_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  absl::StatusOr<int64_t> BumpRetrain(const std::string& user_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);
  // Inside a transaction: other replicas wait for this user's rows until
  // it ends.
  absl::Status LockUser(const std::string& user_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);

  // DATA_LOSS naming the record (its id and sequence, no content).
  absl::Status CorruptRecord(absl::string_view feedback_id, int64_t sequence);

  absl::Mutex database_mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(database_mutex_);
  // PostgreSQL, which other replicas write too: nothing read is cached.
  const bool shared_database_;
  const Vocabulary factory_vocabulary_;
  std::function<void()> on_corrupt_record_;
  // Recently used users' vocabularies as committed, so that validation
  // needs no query. Users without a vocabulary of their own (the factory
  // one) are not cached: callers naming random user ids cannot grow it.
  static constexpr size_t kCachedVocabularies = 4096;
  LruMap<std::string, Vocabulary> vocabularies_
      ABSL_GUARDED_BY(database_mutex_){kCachedVocabularies};

  absl::Mutex queue_mutex_;
  std::deque<QueuedJob*> queue_ ABSL_GUARDED_BY(queue_mutex_);
  bool stopping_ ABSL_GUARDED_BY(queue_mutex_) = false;
  std::thread writer_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_STORE_H_
