#include "services/concept_scoring/score_cache.h"

#include <cstring>
#include <ctime>

#include "absl/strings/str_cat.h"

namespace taaco {
namespace {

const std::vector<std::string>& Migrations() {
  static const auto* migrations = new std::vector<std::string>{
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
  };
  return *migrations;
}

std::string EmbeddingKey(absl::string_view embedder, absl::string_view text) {
  return absl::StrCat(embedder, "\x1f", text);
}

}  // namespace

absl::StatusOr<std::unique_ptr<ScoreCache>> ScoreCache::Open(
    const std::string& path) {
  absl::StatusOr<std::unique_ptr<SqliteDatabase>> database =
      SqliteDatabase::Open(path, Migrations());
  if (!database.ok()) return database.status();
  std::unique_ptr<ScoreCache> cache(new ScoreCache(std::move(*database)));
  if (absl::Status status = cache->LoadMirror(); !status.ok()) return status;
  return cache;
}

std::string ScoreCache::Key(absl::string_view scorer, ComponentType type,
                            absl::string_view component,
                            absl::string_view concept_text) {
  return absl::StrCat(scorer, "\x1f", static_cast<int>(type), "\x1f", component,
                      "\x1f", concept_text);
}

absl::Status ScoreCache::LoadMirror() {
  absl::MutexLock db_lock(&database_mutex_);
  absl::MutexLock lock(&mirror_mutex_);
  absl::StatusOr<SqliteStatement> scores = database_->Prepare(
      "SELECT scorer, component_type, component, concept, rating FROM scores");
  if (!scores.ok()) return scores.status();
  while (true) {
    absl::StatusOr<bool> row = scores->Step();
    if (!row.ok()) return row.status();
    if (!*row) break;
    CachedRating rating;
    rating.scorer = scores->ColumnText(0);
    rating.type = static_cast<ComponentType>(scores->ColumnInt(1));
    rating.component = scores->ColumnText(2);
    rating.concept_text = scores->ColumnText(3);
    rating.rating = static_cast<int>(scores->ColumnInt(4));
    mirror_[Key(rating.scorer, rating.type, rating.component,
                rating.concept_text)] = std::move(rating);
  }
  absl::StatusOr<SqliteStatement> embeddings = database_->Prepare(
      "SELECT embedder, text, dimension, vector FROM embeddings");
  if (!embeddings.ok()) return embeddings.status();
  while (true) {
    absl::StatusOr<bool> row = embeddings->Step();
    if (!row.ok()) return row.status();
    if (!*row) break;
    const std::string blob = embeddings->ColumnBlob(3);
    const int64_t dimension = embeddings->ColumnInt(2);
    if (static_cast<int64_t>(blob.size()) != dimension * 4) continue;
    std::vector<float> vector(dimension);
    std::memcpy(vector.data(), blob.data(), blob.size());
    embeddings_[EmbeddingKey(embeddings->ColumnText(0),
                             embeddings->ColumnText(1))] = std::move(vector);
  }
  return absl::OkStatus();
}

std::optional<ScoreCache::Hit> ScoreCache::Find(
    ComponentType type, absl::string_view component,
    absl::string_view concept_text,
    const std::vector<std::string>& scorers) const {
  absl::ReaderMutexLock lock(&mirror_mutex_);
  for (size_t i = 0; i < scorers.size(); ++i) {
    auto it = mirror_.find(Key(scorers[i], type, component, concept_text));
    if (it != mirror_.end()) return Hit{it->second.rating, static_cast<int>(i)};
  }
  return std::nullopt;
}

absl::Status ScoreCache::WriteRows(
    const std::vector<const CachedRating*>& ratings) {
  absl::StatusOr<SqliteStatement> insert = database_->Prepare(
      "INSERT INTO scores (scorer, component_type, component, concept, rating,"
      " created_unix) VALUES (?1, ?2, ?3, ?4, ?5, ?6)"
      " ON CONFLICT (scorer, component_type, component, concept)"
      " DO UPDATE SET rating = excluded.rating,"
      " created_unix = excluded.created_unix");
  if (!insert.ok()) return insert.status();
  const int64_t now = static_cast<int64_t>(std::time(nullptr));
  for (const CachedRating* rating : ratings) {
    insert->Reset();
    insert->Bind(1, rating->scorer)
        .Bind(2, static_cast<int64_t>(rating->type))
        .Bind(3, rating->component)
        .Bind(4, rating->concept_text)
        .Bind(5, static_cast<int64_t>(rating->rating))
        .Bind(6, now);
    if (absl::Status status = insert->Run(); !status.ok()) return status;
  }
  return absl::OkStatus();
}

absl::Status ScoreCache::Put(const CachedRating& rating) {
  {
    absl::MutexLock lock(&database_mutex_);
    if (absl::Status status = WriteRows({&rating}); !status.ok()) return status;
  }
  absl::MutexLock lock(&mirror_mutex_);
  mirror_[Key(rating.scorer, rating.type, rating.component,
              rating.concept_text)] = rating;
  return absl::OkStatus();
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
  std::vector<const std::string*> changed_keys;
  std::vector<const CachedRating*> changed;
  {
    absl::ReaderMutexLock lock(&mirror_mutex_);
    for (const std::string& key : order) {
      const CachedRating* rating = latest[key];
      auto it = mirror_.find(key);
      if (it != mirror_.end() && it->second.rating == rating->rating) {
        ++counts.unchanged;
      } else {
        changed_keys.push_back(&key);
        changed.push_back(rating);
      }
    }
  }
  if (changed.empty()) return counts;
  {
    absl::MutexLock lock(&database_mutex_);
    if (absl::Status status = database_->Begin(); !status.ok()) return status;
    absl::Status status = WriteRows(changed);
    if (status.ok()) status = database_->Commit();
    if (!status.ok()) {
      database_->Rollback();
      return status;
    }
  }
  absl::MutexLock lock(&mirror_mutex_);
  for (size_t i = 0; i < changed.size(); ++i) {
    mirror_.insert_or_assign(*changed_keys[i], *changed[i]);
  }
  counts.written = static_cast<int64_t>(changed.size());
  return counts;
}

std::vector<CachedRating> ScoreCache::Snapshot(
    const std::vector<std::string>& scorers) const {
  std::vector<CachedRating> out;
  absl::ReaderMutexLock lock(&mirror_mutex_);
  for (const auto& [key, rating] : mirror_) {
    for (const std::string& scorer : scorers) {
      if (rating.scorer == scorer) {
        out.push_back(rating);
        break;
      }
    }
  }
  return out;
}

int64_t ScoreCache::size() const {
  absl::ReaderMutexLock lock(&mirror_mutex_);
  return static_cast<int64_t>(mirror_.size());
}

std::optional<std::vector<float>> ScoreCache::FindEmbedding(
    absl::string_view embedder, absl::string_view text) const {
  absl::ReaderMutexLock lock(&mirror_mutex_);
  auto it = embeddings_.find(EmbeddingKey(embedder, text));
  if (it == embeddings_.end()) return std::nullopt;
  return it->second;
}

absl::Status ScoreCache::PutEmbedding(absl::string_view embedder,
                                      absl::string_view text,
                                      const std::vector<float>& vector) {
  {
    absl::MutexLock lock(&database_mutex_);
    absl::StatusOr<SqliteStatement> insert = database_->Prepare(
        "INSERT OR REPLACE INTO embeddings (embedder, text, dimension, vector)"
        " VALUES (?1, ?2, ?3, ?4)");
    if (!insert.ok()) return insert.status();
    insert->Bind(1, embedder)
        .Bind(2, text)
        .Bind(3, static_cast<int64_t>(vector.size()))
        .BindBlob(
            4, absl::string_view(reinterpret_cast<const char*>(vector.data()),
                                 vector.size() * sizeof(float)));
    if (absl::Status status = insert->Run(); !status.ok()) return status;
  }
  absl::MutexLock lock(&mirror_mutex_);
  embeddings_[EmbeddingKey(embedder, text)] = vector;
  return absl::OkStatus();
}

int64_t ScoreCache::embedding_count() const {
  absl::ReaderMutexLock lock(&mirror_mutex_);
  return static_cast<int64_t>(embeddings_.size());
}

absl::Status ScoreCache::CheckHealth() {
  absl::MutexLock lock(&database_mutex_);
  return database_->CheckHealth();
}

}  // namespace taaco
