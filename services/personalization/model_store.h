#ifndef TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_
#define TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/core/model/replay_figures.h"
#include "common/storage/sql_database.h"

namespace taaco {

// What is known about one trained model version besides its weights.
struct ModelMeta {
  int64_t version = 0;
  int feedback_count = 0;
  int datapoints = 0;
  double train_loss = 0;
  double train_accuracy = 0;
  int64_t trained_unix_ms = 0;
  std::string config;
  // TrainingFingerprint::Hex of what it was trained from; empty if unknown.
  std::string trained_from;
  // Set when loaded in place of a newer stored version that is corrupt.
  bool older_than_stored = false;

  // Whether it passed its promotion check (or was served by a rollback).
  // A version that did not is kept but never served on its own.
  bool promoted = true;
  // Why it was not promoted; empty if it was.
  std::string rejection_reason;
  // Its promotion check: its own replay, the new prohibited errors (where
  // it acts and the baseline did not), what it was compared with ("version
  // 7", "prior version 3"; empty: nothing) and that one's replay. For a
  // population prior, `replay` is its training's figures on contributors'
  // feedback each left out of it in turn.
  ReplayFigures replay;
  int new_prohibited = 0;
  std::string baseline;
  ReplayFigures baseline_replay;
  // A population prior: salted digests of its contributors' ids, so that a
  // later training can tell whether all of them still consent.
  std::string contributors;
};

// Which version serves a user, and whether a rollback pinned it there.
struct ServingVersion {
  int64_t version = 0;  // 0: none
  bool pinned = false;
};

struct ModelRecord {
  ModelMeta meta;
  std::string blob;  // ModelTrainer::Serialize
};

// Model blobs per user and version, in an SQLite file or in PostgreSQL
// shared by replicas, and which version serves each user. A new version is
// written in one transaction (so readers see the old or the new one, never
// half); it serves if it was promoted and no rollback pinned the serving
// one. The newest `versions_kept` are kept, and the serving one whatever
// its age. Thread-safe.
class ModelStore {
 public:
  static constexpr int kDefaultVersionsKept = 5;
  // The rejection_reason of a version trained while a rollback pinned the
  // serving one (it was not judged worse).
  static constexpr char kPinnedReason[] =
      "the serving version is pinned by a rollback";
  // Whose versions the population prior is stored as: the empty id, which
  // no user's id can be.
  static constexpr char kPriorOwner[] = "";

  // `spec`: an SQLite file, or a postgresql:// URL (OpenSqlDatabase).
  static absl::StatusOr<std::unique_ptr<ModelStore>> Open(
      const std::string& spec, int versions_kept = kDefaultVersionsKept);
  // Personalization's schema: models, the decision journal, the audit log
  // (which open connections of their own with it).
  static const SqlMigrations& Schema();

  // True where other processes write the same models (PostgreSQL): what
  // this one holds in memory must be checked against the store.
  bool shared() const { return shared_; }

  // Called with false when storing a model fails in the engine (a full
  // disk, a lost server) and with true when one is stored again.
  void set_on_writable(std::function<void(bool)> on_writable);

  // Stores `record` as the user's next version, serving if
  // `record.meta.promoted` and the serving version is not pinned (then it
  // is stored as rejected, saying so). Returns its meta as stored.
  absl::StatusOr<ModelMeta> Put(const std::string& user_id,
                                const ModelRecord& record);
  // Stores `record` as the next, serving version and deletes every older
  // one, leaving no trace of them in the file or its log.
  absl::StatusOr<int64_t> Replace(const std::string& user_id,
                                  const ModelRecord& record);
  // The serving version; with `below`, the newest promoted version below
  // it instead (what serves when the serving blob is corrupt). nullopt if
  // there is none.
  absl::StatusOr<std::optional<ModelRecord>> Serving(
      const std::string& user_id,
      int64_t below = std::numeric_limits<int64_t>::max());
  // One stored version, or nullopt.
  absl::StatusOr<std::optional<ModelRecord>> Version(const std::string& user_id,
                                                     int64_t version);
  // Serves `version` from now on, pinned (a rollback) or not; NOT_FOUND if
  // it is not stored.
  absl::Status Serve(const std::string& user_id, int64_t version, bool pinned);
  // Ends a pin: the next promoted version serves again.
  absl::Status Unpin(const std::string& user_id);
  // Every stored version's meta, newest first, without weights.
  absl::StatusOr<std::vector<ModelMeta>> Versions(const std::string& user_id);
  // Deletes every version, leaving no trace of them in the file or its
  // log; returns how many there were.
  absl::StatusOr<int> DeleteAll(const std::string& user_id);
  // Which version serves (version 0 if none).
  absl::StatusOr<ServingVersion> ServingOf(const std::string& user_id);
  // The newest stored version's meta (served or not), without its weights.
  absl::StatusOr<std::optional<ModelMeta>> LatestMeta(
      const std::string& user_id);

  // So that two replicas never train one user at once: false while another
  // process holds the user's lease (a connection-level advisory lock in
  // PostgreSQL, given up with a dead replica's connection; always true with
  // SQLite).
  absl::StatusOr<bool> TryTrainingLease(const std::string& user_id);
  void ReleaseTrainingLease(const std::string& user_id);

 private:
  // One row by `where` (bound: ?1 user, ?2 a version), newest first.
  absl::StatusOr<std::optional<ModelRecord>> Row(const std::string& user_id,
                                                 const std::string& where,
                                                 int64_t version,
                                                 bool with_blob)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Put's transaction, and how its writes ended reported.
  absl::StatusOr<ModelMeta> PutKeeping(const std::string& user_id,
                                       const ModelRecord& record,
                                       int kept_versions)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  absl::StatusOr<ModelMeta> PutInTransaction(const std::string& user_id,
                                             const ModelRecord& record,
                                             int kept_versions)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  absl::Status ServeInTransaction(const std::string& user_id, int64_t version,
                                  bool pinned)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  ModelStore(std::unique_ptr<SqlDatabase> database, int versions_kept)
      : shared_(database->shared()),
        versions_kept_(versions_kept < 1 ? 1 : versions_kept),
        database_(std::move(database)) {}
  const bool shared_;
  const int versions_kept_;
  absl::Mutex mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_
