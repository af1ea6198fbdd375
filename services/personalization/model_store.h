#ifndef TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_
#define TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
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
};

struct ModelRecord {
  ModelMeta meta;
  std::string blob;  // ModelTrainer::Serialize
};

// Model blobs per user and version, in an SQLite file or in PostgreSQL
// shared by replicas. A new version is written in one transaction (so
// readers see the old or the new one, never half), and only the newest
// kKeptVersions are kept. Thread-safe.
class ModelStore {
 public:
  static constexpr int kKeptVersions = 2;
  // Whose versions the population prior is stored as: the empty id, which
  // no user's id can be.
  static constexpr char kPriorOwner[] = "";

  // `spec`: an SQLite file, or a postgresql:// URL (OpenSqlDatabase).
  static absl::StatusOr<std::unique_ptr<ModelStore>> Open(
      const std::string& spec);
  // Personalization's schema: models, the decision journal, the audit log
  // (which open connections of their own with it).
  static const SqlMigrations& Schema();

  // True where other processes write the same models (PostgreSQL): what
  // this one holds in memory must be checked against the store.
  bool shared() const { return shared_; }

  // Called with false when storing a model fails in the engine (a full
  // disk, a lost server) and with true when one is stored again.
  void set_on_writable(std::function<void(bool)> on_writable);

  // Stores `record` as the user's next version; returns that version.
  absl::StatusOr<int64_t> Put(const std::string& user_id,
                              const ModelRecord& record);
  // Stores `record` as the next version and deletes every older one,
  // leaving no trace of them in the file or its log.
  absl::StatusOr<int64_t> Replace(const std::string& user_id,
                                  const ModelRecord& record);
  // The newest version below `below` (any, by default), or nullopt.
  absl::StatusOr<std::optional<ModelRecord>> Latest(
      const std::string& user_id,
      int64_t below = std::numeric_limits<int64_t>::max());
  // Deletes every version, leaving no trace of them in the file or its
  // log; returns how many there were.
  absl::StatusOr<int> DeleteAll(const std::string& user_id);
  // The newest stored version, 0 if none.
  absl::StatusOr<int64_t> LatestVersion(const std::string& user_id);
  // The newest stored version's meta, without reading its weights.
  absl::StatusOr<std::optional<ModelMeta>> LatestMeta(
      const std::string& user_id);

  // So that two replicas never train one user at once: false while another
  // process holds the user's lease (a connection-level advisory lock in
  // PostgreSQL, given up with a dead replica's connection; always true with
  // SQLite).
  absl::StatusOr<bool> TryTrainingLease(const std::string& user_id);
  void ReleaseTrainingLease(const std::string& user_id);

 private:
  absl::StatusOr<std::optional<ModelRecord>> LatestRow(
      const std::string& user_id, int64_t below, bool with_blob);
  absl::StatusOr<int64_t> PutKeeping(const std::string& user_id,
                                     const ModelRecord& record,
                                     int kept_versions)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  explicit ModelStore(std::unique_ptr<SqlDatabase> database)
      : shared_(database->dialect() == SqlDialect::kPostgres),
        database_(std::move(database)) {}
  const bool shared_;
  absl::Mutex mutex_;
  std::unique_ptr<SqlDatabase> database_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_MODEL_STORE_H_
