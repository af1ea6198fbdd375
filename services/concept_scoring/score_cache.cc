#include "services/concept_scoring/score_cache.h"

#include <cstring>
#include <ctime>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/audit/audit_log.h"
#include "common/storage/sql_transaction.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"

namespace taaco {

const SqlMigrations& ScoreCache::Schema() {
  static const auto* migrations = new SqlMigrations{
      .name = "concept_scoring",
      .sqlite =
          {
              // 1: scores and embeddings.
              "CREATE TABLE scores ("
              "  scorer TEXT NOT NULL, component_type INTEGER NOT NULL,"
              "  component TEXT NOT NULL, concept TEXT NOT NULL,"
              "  rating INTEGER NOT NULL CHECK (rating BETWEEN 1 AND 10),"
              "  created_unix INTEGER NOT NULL,"
              "  PRIMARY KEY (scorer, component_type, component, concept)"
              ") WITHOUT ROWID;"
              "CREATE TABLE embeddings ("
              "  embedder TEXT NOT NULL, text TEXT NOT NULL,"
              "  dimension INTEGER NOT NULL, vector BLOB NOT NULL,"
              "  PRIMARY KEY (embedder, text)"
              ") WITHOUT ROWID;",
              // 2: the revision imports bump (replicas read it).
              "CREATE TABLE score_revision ("
              "  id INTEGER PRIMARY KEY CHECK (id = 1),"
              "  revision INTEGER NOT NULL);"
              "INSERT INTO score_revision (id, revision) VALUES (1, 0);",
              // 3: the audit log (AuditLog).
              AuditLog::Schema(SqlDialect::kSqlite),
          },
      .postgres =
          {
              // 1: the schema SQLite reaches at its version 2.
              "CREATE TABLE scores ("
              "  scorer TEXT NOT NULL, component_type INTEGER NOT NULL,"
              "  component TEXT NOT NULL, concept TEXT NOT NULL,"
              "  rating INTEGER NOT NULL CHECK (rating BETWEEN 1 AND 10),"
              "  created_unix BIGINT NOT NULL,"
              "  PRIMARY KEY (scorer, component_type, component, concept));"
              "CREATE TABLE embeddings ("
              "  embedder TEXT NOT NULL, text TEXT NOT NULL,"
              "  dimension INTEGER NOT NULL, vector BYTEA NOT NULL,"
              "  PRIMARY KEY (embedder, text));"
              "CREATE TABLE score_revision ("
              "  id INTEGER PRIMARY KEY CHECK (id = 1),"
              "  revision BIGINT NOT NULL);"
              "INSERT INTO score_revision (id, revision) VALUES (1, 0);",
              // 2: as SQLite's 3.
              AuditLog::Schema(SqlDialect::kPostgres),
          },
  };
  return *migrations;
}

namespace {

// A rating's row, bound by BindRatingRow; the caller says what a row
// already there becomes.
constexpr char kInsertRatingSql[] =
    "INSERT INTO scores (scorer, component_type, component, concept,"
    " rating, created_unix) VALUES (?1, ?2, ?3, ?4, ?5, ?6)"
    " ON CONFLICT (scorer, component_type, component, concept)";

// Binds a rating's row, (scorer, type, component, concept, rating,
// created), to ?1-?6 of kInsertRatingSql.
void BindRatingRow(SqlStatement& insert, const CachedRating& rating,
                   int64_t created_unix) {
  insert.Bind(1, rating.scorer)
      .Bind(2, static_cast<int64_t>(rating.type))
      .Bind(3, rating.component)
      .Bind(4, rating.concept_text)
      .Bind(5, static_cast<int64_t>(rating.rating))
      .Bind(6, created_unix);
}

std::string EmbeddingKey(absl::string_view embedder, absl::string_view text) {
  return absl::StrCat(embedder, "\x1f", text);
}

}  // namespace

absl::StatusOr<std::unique_ptr<ScoreCache>> ScoreCache::Open(
    const std::string& spec, ScoreCacheOptions options) {
  ASSIGN_OR_RETURN(std::unique_ptr<SqlDatabase> writer,
                   OpenSqlDatabase(spec, Schema()));
  ASSIGN_OR_RETURN(std::unique_ptr<SqlDatabase> reader,
                   OpenSqlDatabase(spec, Schema()));
  auto cache = std::unique_ptr<ScoreCache>(
      new ScoreCache(std::move(writer), std::move(reader), options));
  if (cache->shared_) {
    // The revision from now on: an import after this point is one this
    // replica must hear of, even for ratings it remembers from its own Put.
    ASSIGN_OR_RETURN(int64_t revision, cache->ReadRevision());
    absl::MutexLock lock(&cache->revision_mutex_);
    cache->revision_ = revision;
    cache->revision_checked_ = absl::Now();
  }
  return cache;
}

std::string ScoreCache::Key(absl::string_view scorer, ComponentType type,
                            absl::string_view component,
                            absl::string_view concept_text) {
  return absl::StrCat(scorer, "\x1f", static_cast<int>(type), "\x1f", component,
                      "\x1f", concept_text);
}

absl::StatusOr<int> ScoreCache::StoredRating(absl::string_view scorer,
                                             ComponentType type,
                                             absl::string_view component,
                                             absl::string_view concept_text) {
  absl::MutexLock lock(&reader_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      reader_->Prepare(
          "SELECT rating FROM scores WHERE scorer = ?1 AND component_type = ?2"
          " AND component = ?3 AND concept = ?4"));
  select.Bind(1, scorer)
      .Bind(2, static_cast<int64_t>(type))
      .Bind(3, component)
      .Bind(4, concept_text);
  ASSIGN_OR_RETURN(bool row, select.Step());
  return row ? static_cast<int>(select.ColumnInt(0)) : 0;
}

absl::StatusOr<int64_t> ScoreCache::ReadRevision() {
  absl::MutexLock lock(&reader_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      reader_->Prepare("SELECT revision FROM score_revision WHERE id = 1"));
  ASSIGN_OR_RETURN(bool row, select.Step());
  return row ? select.ColumnInt(0) : 0;
}

void ScoreCache::ForgetIfRevised(absl::Time now) {
  {
    absl::MutexLock lock(&revision_mutex_);
    if (now - revision_checked_ < options_.shared_revision_check) return;
    revision_checked_ = now;
  }
  absl::StatusOr<int64_t> revision = ReadRevision();
  if (!revision.ok()) {
    Log(LogLevel::kWarning, "score_revision_read_failed",
        {{"error", std::string(revision.status().message())}});
    return;
  }
  bool revised;
  {
    absl::MutexLock lock(&revision_mutex_);
    revised = *revision != revision_;
    revision_ = *revision;
  }
  if (!revised) return;
  absl::MutexLock lock(&memory_mutex_);
  ratings_.Clear();
  ++write_epoch_;
}

std::optional<ScoreCache::Hit> ScoreCache::Find(
    ComponentType type, absl::string_view component,
    absl::string_view concept_text, const std::vector<std::string>& scorers) {
  // Times matter only to replicas sharing the store; a lone process skips
  // the clock read on this hot path.
  const absl::Time now = shared_ ? absl::Now() : absl::InfinitePast();
  if (shared_) ForgetIfRevised(now);
  for (size_t i = 0; i < scorers.size(); ++i) {
    const std::string key = Key(scorers[i], type, component, concept_text);
    uint64_t epoch;
    {
      absl::MutexLock lock(&memory_mutex_);
      if (const Remembered* remembered = ratings_.Find(key);
          remembered != nullptr &&
          (remembered->rating > 0 || !shared_ ||
           now - remembered->noted < options_.shared_absence_ttl)) {
        if (remembered->rating > 0) {
          return Hit{remembered->rating, static_cast<int>(i)};
        }
        continue;  // known: this scorer has none
      }
      epoch = write_epoch_;
    }
    absl::StatusOr<int> stored =
        StoredRating(scorers[i], type, component, concept_text);
    if (!stored.ok()) {
      Log(LogLevel::kWarning, "score_lookup_failed",
          {{"error", std::string(stored.status().message())}});
      continue;
    }
    absl::MutexLock lock(&memory_mutex_);
    if (*stored > 0 || epoch == write_epoch_) {
      ratings_.Put(key, Remembered{*stored, now});
    }
    if (*stored > 0) return Hit{*stored, static_cast<int>(i)};
  }
  return std::nullopt;
}

absl::Status ScoreCache::WriteRows(
    const std::vector<const CachedRating*>& ratings) {
  ASSIGN_OR_RETURN(
      SqlStatement insert,
      writer_->Prepare(absl::StrCat(kInsertRatingSql,
                                    " DO UPDATE SET rating = excluded.rating,"
                                    " created_unix = excluded.created_unix")));
  const int64_t now = static_cast<int64_t>(std::time(nullptr));
  for (const CachedRating* rating : ratings) {
    insert.Reset();
    BindRatingRow(insert, *rating, now);
    RETURN_IF_ERROR(insert.Run());
  }
  return absl::OkStatus();
}

void ScoreCache::Remember(const CachedRating& rating, absl::Time now) {
  ratings_.Put(
      Key(rating.scorer, rating.type, rating.component, rating.concept_text),
      Remembered{rating.rating, now});
}

absl::StatusOr<int> ScoreCache::Put(const CachedRating& rating) {
  CachedRating stored = rating;
  {
    absl::MutexLock lock(&writer_mutex_);
    // The no-op update makes RETURNING yield the row that was there.
    ASSIGN_OR_RETURN(
        SqlStatement insert,
        writer_->Prepare(absl::StrCat(
            kInsertRatingSql,
            " DO UPDATE SET rating = scores.rating RETURNING rating")));
    BindRatingRow(insert, rating, static_cast<int64_t>(std::time(nullptr)));
    absl::StatusOr<bool> row = insert.Step();
    if (!row.ok()) {
      writer_->ReportWrite(row.status());
      return row.status();
    }
    if (!*row) return absl::InternalError("storage: upsert returned no row");
    stored.rating = static_cast<int>(insert.ColumnInt(0));
    absl::Status finished = insert.Run();
    writer_->ReportWrite(finished);
    if (!finished.ok()) return finished;
  }
  writes_.fetch_add(1, std::memory_order_relaxed);
  absl::MutexLock lock(&memory_mutex_);
  ++write_epoch_;
  Remember(stored, absl::Now());
  return stored.rating;
}

absl::StatusOr<ScoreCache::ImportCounts> ScoreCache::Import(
    const std::vector<CachedRating>& ratings) {
  ImportCounts counts;
  // A pair listed twice: the later line wins, as in the dataset's files.
  absl::flat_hash_map<std::string, const CachedRating*> latest;
  std::vector<std::string> order;
  for (const CachedRating& rating : ratings) {
    std::string key =
        Key(rating.scorer, rating.type, rating.component, rating.concept_text);
    auto [it, inserted] = latest.insert_or_assign(key, &rating);
    if (inserted) order.push_back(std::move(key));
  }
  std::vector<const CachedRating*> changed;
  for (const std::string& key : order) {
    const CachedRating* rating = latest[key];
    ASSIGN_OR_RETURN(int stored,
                     StoredRating(rating->scorer, rating->type,
                                  rating->component, rating->concept_text));
    if (stored == rating->rating) {
      ++counts.unchanged;
    } else {
      changed.push_back(rating);
    }
  }
  if (changed.empty()) return counts;
  {
    absl::MutexLock lock(&writer_mutex_);
    // Every failure here is the engine's.
    const absl::Status status = [&]() -> absl::Status {
      ASSIGN_OR_RETURN(SqlTransaction transaction,
                       SqlTransaction::Begin(*writer_));
      RETURN_IF_ERROR(WriteRows(changed));
      RETURN_IF_ERROR(writer_->Execute(
          "UPDATE score_revision SET revision = revision + 1 WHERE id = 1"));
      return transaction.Commit();
    }();
    writer_->ReportWrite(status);
    RETURN_IF_ERROR(status);
  }
  writes_.fetch_add(static_cast<int64_t>(changed.size()),
                    std::memory_order_relaxed);
  const absl::Time now = absl::Now();
  absl::MutexLock lock(&memory_mutex_);
  ++write_epoch_;
  for (const CachedRating* rating : changed) Remember(*rating, now);
  counts.written = static_cast<int64_t>(changed.size());
  return counts;
}

absl::StatusOr<std::vector<CachedRating>> ScoreCache::Snapshot(
    const std::vector<std::string>& scorers, int64_t limit) {
  std::vector<CachedRating> out;
  if (scorers.empty()) return out;
  // ?1 is the limit; ?2... the scorers, in the order of their priority.
  std::string in_list, priority;
  for (size_t i = 0; i < scorers.size(); ++i) {
    absl::StrAppend(&in_list, i == 0 ? "" : ", ", "?", i + 2);
    absl::StrAppend(&priority, " WHEN ?", i + 2, " THEN ", i);
  }
  absl::MutexLock lock(&reader_mutex_);
  ASSIGN_OR_RETURN(
      SqlStatement select,
      reader_->Prepare(absl::StrCat("SELECT scorer, component_type, component, "
                                    "concept, rating FROM scores"
                                    " WHERE scorer IN (",
                                    in_list, ") ORDER BY CASE scorer", priority,
                                    " END, created_unix DESC LIMIT ?1")));
  select.Bind(1, limit);
  for (size_t i = 0; i < scorers.size(); ++i) {
    select.Bind(static_cast<int>(i) + 2, scorers[i]);
  }
  while (true) {
    ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    CachedRating& rating = out.emplace_back();
    rating.scorer = select.ColumnText(0);
    rating.type = static_cast<ComponentType>(select.ColumnInt(1));
    rating.component = select.ColumnText(2);
    rating.concept_text = select.ColumnText(3);
    rating.rating = static_cast<int>(select.ColumnInt(4));
  }
  return out;
}

int64_t ScoreCache::size() { return CountRows("SELECT count(*) FROM scores"); }

int64_t ScoreCache::CountRows(const char* count_sql) {
  absl::MutexLock lock(&reader_mutex_);
  absl::StatusOr<SqlStatement> count = reader_->Prepare(count_sql);
  if (!count.ok() || !count->Step().value_or(false)) return -1;
  return count->ColumnInt(0);
}

std::optional<std::vector<float>> ScoreCache::FindEmbedding(
    absl::string_view embedder, absl::string_view text) {
  const std::string key = EmbeddingKey(embedder, text);
  {
    absl::MutexLock lock(&memory_mutex_);
    if (const std::vector<float>* vector = embeddings_.Find(key)) {
      return *vector;
    }
  }
  absl::MutexLock lock(&reader_mutex_);
  absl::StatusOr<SqlStatement> select = reader_->Prepare(
      "SELECT dimension, vector FROM embeddings WHERE embedder = ?1 AND text = "
      "?2");
  if (!select.ok()) return std::nullopt;
  select->Bind(1, embedder).Bind(2, text);
  if (!select->Step().value_or(false)) return std::nullopt;
  const int64_t dimension = select->ColumnInt(0);
  const std::string blob = select->ColumnBlob(1);
  if (dimension <= 0 || static_cast<int64_t>(blob.size()) != dimension * 4) {
    Log(LogLevel::kWarning, "corrupt_embedding_row",
        {{"embedder", std::string(embedder)}});
    return std::nullopt;
  }
  std::vector<float> vector(dimension);
  std::memcpy(vector.data(), blob.data(), blob.size());
  absl::MutexLock memory_lock(&memory_mutex_);
  embeddings_.Put(key, vector);
  return vector;
}

absl::Status ScoreCache::PutEmbedding(absl::string_view embedder,
                                      absl::string_view text,
                                      const std::vector<float>& vector) {
  {
    absl::MutexLock lock(&writer_mutex_);
    ASSIGN_OR_RETURN(
        SqlStatement insert,
        writer_->Prepare(
            "INSERT INTO embeddings (embedder, text, dimension, vector)"
            " VALUES (?1, ?2, ?3, ?4) ON CONFLICT (embedder, text) DO UPDATE"
            " SET dimension = excluded.dimension, vector = excluded.vector"));
    insert.Bind(1, embedder)
        .Bind(2, text)
        .Bind(3, static_cast<int64_t>(vector.size()))
        .BindBlob(
            4, absl::string_view(reinterpret_cast<const char*>(vector.data()),
                                 vector.size() * sizeof(float)));
    absl::Status status = insert.Run();
    writer_->ReportWrite(status);
    if (!status.ok()) return status;
  }
  absl::MutexLock lock(&memory_mutex_);
  embeddings_.Put(EmbeddingKey(embedder, text), vector);
  return absl::OkStatus();
}

int64_t ScoreCache::embedding_count() {
  return CountRows("SELECT count(*) FROM embeddings");
}

void ScoreCache::set_on_writable(std::function<void(bool)> on_writable) {
  absl::MutexLock lock(&writer_mutex_);
  writer_->set_write_listener(std::move(on_writable));
}

absl::Status ScoreCache::CheckHealth() {
  absl::MutexLock lock(&writer_mutex_);
  return writer_->CheckHealth();
}

}  // namespace taaco
