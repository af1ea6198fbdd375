#ifndef TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/core/domain/task_types.h"
#include "common/storage/sql_database.h"
#include "common/util/lru_map.h"

namespace taaco {

// One cached answer of the commonsense step.
struct CachedRating {
  ComponentType type = ComponentType::kAction;
  std::string component;     // normalized
  std::string concept_text;  // normalized
  std::string scorer;        // model name + prompt version
  int rating = 1;            // the raw 1-10 answer
};

struct ScoreCacheOptions {
  // Ratings (and known absences) kept in memory, most recently used; the
  // rest are read from SQLite when asked for. Every Predict asks for ~50
  // pairs, mostly the same ones, so a hit costs a hash lookup.
  size_t memory_ratings = 500000;
  size_t memory_embeddings = 100000;
  // With replicas sharing PostgreSQL: how long a pair known to be absent is
  // believed absent (another replica may rate it meanwhile), and how often
  // the store's revision is read to learn of ratings an import replaced.
  absl::Duration shared_absence_ttl = absl::Seconds(1);
  absl::Duration shared_revision_check = absl::Seconds(1);
};

// The persistent score and embedding cache: the store (an SQLite file in
// WAL mode, or PostgreSQL shared by replicas) is the source of truth;
// bounded LRU maps in front of it answer the pairs in use without a query,
// whatever callers ask for. Keys are normalized texts (NormalizeText) plus
// the scorer, so entries of different models never mix. Writes go through
// one connection, lookups of what memory lacks through another. A pair is
// rated once: the first rating stored is the one every replica serves;
// only an import replaces ratings, and it bumps a revision that makes the
// other replicas forget what they remembered. Thread-safe.
class ScoreCache {
 public:
  // `spec`: an SQLite file, or a postgresql:// URL (OpenSqlDatabase).
  static absl::StatusOr<std::unique_ptr<ScoreCache>> Open(
      const std::string& spec, ScoreCacheOptions options = {});
  // concept-scoring's schema: scores, embeddings, the audit log (which
  // opens a connection of its own with it).
  static const SqlMigrations& Schema();

  // A hit: the rating and the index into the `scorers` argument of the
  // scorer that produced it.
  struct Hit {
    int rating = 0;
    int scorer_index = 0;
  };
  // The rating of the first scorer in `scorers` that has the pair. Texts must
  // already be normalized. A storage error counts as a miss (and is logged).
  std::optional<Hit> Find(ComponentType type, absl::string_view component,
                          absl::string_view concept_text,
                          const std::vector<std::string>& scorers);

  // Stores one rating durably unless the pair already has one (another
  // replica, a concurrent import); returns the rating the store now holds.
  absl::StatusOr<int> Put(const CachedRating& rating);
  // Called with false when a write fails in the engine (a full disk, a
  // lost server) and with true when one succeeds again.
  void set_on_writable(std::function<void(bool)> on_writable);

  struct ImportCounts {
    int64_t written = 0;
    int64_t unchanged = 0;
  };
  // Stores (or replaces) many ratings in one transaction; entries already
  // present with the same rating count as unchanged, so importing twice
  // writes nothing.
  absl::StatusOr<ImportCounts> Import(const std::vector<CachedRating>& ratings);

  // At most `limit` cached ratings of `scorers`, those of earlier scorers
  // first, then the newest (for the estimator).
  absl::StatusOr<std::vector<CachedRating>> Snapshot(
      const std::vector<std::string>& scorers, int64_t limit);

  // Rows in the store (a query: for stats and logs).
  int64_t size();
  // Ratings written since the cache was opened (for rebuilding what
  // depends on them now and then).
  int64_t writes() const { return writes_.load(std::memory_order_relaxed); }

  // Embeddings by (normalized text, embedder).
  std::optional<std::vector<float>> FindEmbedding(absl::string_view embedder,
                                                  absl::string_view text);
  absl::Status PutEmbedding(absl::string_view embedder, absl::string_view text,
                            const std::vector<float>& vector);
  int64_t embedding_count();

  // Fails when the store has become unusable (the health service reports
  // it).
  absl::Status CheckHealth();

  // True on PostgreSQL, where other replicas may write.
  bool shared() const { return shared_; }

 private:
  // A rating in memory; 0 records that the store had none when `noted`.
  struct Remembered {
    int rating = 0;
    absl::Time noted;
  };

  ScoreCache(std::unique_ptr<SqlDatabase> writer,
             std::unique_ptr<SqlDatabase> reader, ScoreCacheOptions options)
      : options_(options),
        shared_(writer->shared()),
        writer_(std::move(writer)),
        reader_(std::move(reader)),
        ratings_(options.memory_ratings),
        embeddings_(options.memory_embeddings) {}
  // The count one `SELECT count(*)` reads; -1 if it cannot be read.
  int64_t CountRows(const char* count_sql);
  static std::string Key(absl::string_view scorer, ComponentType type,
                         absl::string_view component,
                         absl::string_view concept_text);
  // The pair's rating by `scorer` as stored (0 if none).
  absl::StatusOr<int> StoredRating(absl::string_view scorer, ComponentType type,
                                   absl::string_view component,
                                   absl::string_view concept_text);
  // Upserts the rows with one prepared statement.
  absl::Status WriteRows(const std::vector<const CachedRating*>& ratings)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(writer_mutex_);
  void Remember(const CachedRating& rating, absl::Time now)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(memory_mutex_);
  absl::StatusOr<int64_t> ReadRevision();
  // Shared store: at most once per shared_revision_check, reads the
  // revision and forgets every remembered rating if an import changed it.
  void ForgetIfRevised(absl::Time now);

  const ScoreCacheOptions options_;
  const bool shared_;
  absl::Mutex writer_mutex_;
  std::unique_ptr<SqlDatabase> writer_ ABSL_GUARDED_BY(writer_mutex_);
  absl::Mutex reader_mutex_;
  std::unique_ptr<SqlDatabase> reader_ ABSL_GUARDED_BY(reader_mutex_);

  absl::Mutex memory_mutex_;
  LruMap<std::string, Remembered> ratings_ ABSL_GUARDED_BY(memory_mutex_);
  LruMap<std::string, std::vector<float>> embeddings_
      ABSL_GUARDED_BY(memory_mutex_);
  // Bumped by every write, so that a lookup that read the store before a
  // write finished does not remember an absence the write just ended.
  uint64_t write_epoch_ ABSL_GUARDED_BY(memory_mutex_) = 0;
  std::atomic<int64_t> writes_{0};
  absl::Mutex revision_mutex_;
  absl::Time revision_checked_ ABSL_GUARDED_BY(revision_mutex_) =
      absl::InfinitePast();
  int64_t revision_ ABSL_GUARDED_BY(revision_mutex_) = 0;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
