#ifndef TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "common/core/domain/task_types.h"
#include "common/storage/sqlite_database.h"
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
};

// The persistent score and embedding cache: SQLite (WAL) is the store and
// the source of truth; bounded LRU maps in front of it answer the pairs in
// use without a query, whatever callers ask for. Keys are normalized texts
// (NormalizeText) plus the scorer, so entries of different models never
// mix. Writes go through one connection, lookups of what memory lacks
// through another (WAL lets them run side by side). Thread-safe.
class ScoreCache {
 public:
  static absl::StatusOr<std::unique_ptr<ScoreCache>> Open(
      const std::string& path, ScoreCacheOptions options = {});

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

  // Stores (or replaces) one rating durably, then in memory.
  absl::Status Put(const CachedRating& rating);

  struct ImportCounts {
    int64_t written = 0;
    int64_t unchanged = 0;
  };
  // Stores many ratings in one transaction; entries already present with the
  // same rating count as unchanged, so importing twice writes nothing.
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

  // Fails when the file has become unusable (the health service reports it).
  absl::Status CheckHealth();

 private:
  ScoreCache(std::unique_ptr<SqliteDatabase> writer,
             std::unique_ptr<SqliteDatabase> reader, ScoreCacheOptions options)
      : writer_(std::move(writer)),
        reader_(std::move(reader)),
        ratings_(options.memory_ratings),
        embeddings_(options.memory_embeddings) {}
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
  void Remember(const CachedRating& rating);

  absl::Mutex writer_mutex_;
  std::unique_ptr<SqliteDatabase> writer_ ABSL_GUARDED_BY(writer_mutex_);
  absl::Mutex reader_mutex_;
  std::unique_ptr<SqliteDatabase> reader_ ABSL_GUARDED_BY(reader_mutex_);

  absl::Mutex memory_mutex_;
  // Rating by Key; 0 records that the store has none for that scorer.
  LruMap<std::string, int> ratings_ ABSL_GUARDED_BY(memory_mutex_);
  LruMap<std::string, std::vector<float>> embeddings_
      ABSL_GUARDED_BY(memory_mutex_);
  // Bumped by every write, so that a lookup that read the store before a
  // write finished does not remember an absence the write just ended.
  uint64_t write_epoch_ ABSL_GUARDED_BY(memory_mutex_) = 0;
  std::atomic<int64_t> writes_{0};
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
