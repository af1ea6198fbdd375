#ifndef TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
#define TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "common/core/task_types.h"
#include "common/storage/sqlite_database.h"

namespace taaco {

// One cached answer of the commonsense step.
struct CachedRating {
  ComponentType type = ComponentType::kAction;
  std::string component;     // normalized
  std::string concept_text;  // normalized
  std::string scorer;        // model name + prompt version
  int rating = 1;            // the raw 1-10 answer
};

// The persistent score and embedding cache: SQLite (WAL) as the durable
// store, with an in-memory mirror of all score rows so that hits cost a hash
// lookup rather than a query (every Predict asks for ~50 pairs). Keys are
// normalized texts (NormalizeText) plus the scorer, so entries of different
// models never mix. Thread-safe.
class ScoreCache {
 public:
  static absl::StatusOr<std::unique_ptr<ScoreCache>> Open(
      const std::string& path);

  // A hit: the rating and the index into the `scorers` argument of the
  // scorer that produced it.
  struct Hit {
    int rating = 0;
    int scorer_index = 0;
  };
  // The rating of the first scorer in `scorers` that has the pair. Texts must
  // already be normalized.
  std::optional<Hit> Find(ComponentType type, absl::string_view component,
                          absl::string_view concept_text,
                          const std::vector<std::string>& scorers) const;

  // Stores (or replaces) one rating durably, then in memory.
  absl::Status Put(const CachedRating& rating);

  struct ImportCounts {
    int64_t written = 0;
    int64_t unchanged = 0;
  };
  // Stores many ratings in one transaction; entries already present with the
  // same rating count as unchanged, so importing twice writes nothing.
  absl::StatusOr<ImportCounts> Import(const std::vector<CachedRating>& ratings);

  // Every cached rating of `scorers` (for the estimator).
  std::vector<CachedRating> Snapshot(
      const std::vector<std::string>& scorers) const;

  int64_t size() const;

  // Embeddings by (normalized text, embedder).
  std::optional<std::vector<float>> FindEmbedding(absl::string_view embedder,
                                                  absl::string_view text) const;
  absl::Status PutEmbedding(absl::string_view embedder, absl::string_view text,
                            const std::vector<float>& vector);
  int64_t embedding_count() const;

  // Fails when the file has become unusable (the health service reports it).
  absl::Status CheckHealth();

 private:
  explicit ScoreCache(std::unique_ptr<SqliteDatabase> database)
      : database_(std::move(database)) {}
  static std::string Key(absl::string_view scorer, ComponentType type,
                         absl::string_view component,
                         absl::string_view concept_text);
  absl::Status LoadMirror();
  // Upserts the rows with one prepared statement.
  absl::Status WriteRows(const std::vector<const CachedRating*>& ratings)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(database_mutex_);

  mutable absl::Mutex database_mutex_;
  std::unique_ptr<SqliteDatabase> database_ ABSL_GUARDED_BY(database_mutex_);

  mutable absl::Mutex mirror_mutex_;
  absl::flat_hash_map<std::string, CachedRating> mirror_
      ABSL_GUARDED_BY(mirror_mutex_);
  absl::flat_hash_map<std::string, std::vector<float>> embeddings_
      ABSL_GUARDED_BY(mirror_mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_SCORE_CACHE_H_
