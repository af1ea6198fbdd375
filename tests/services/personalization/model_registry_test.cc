// ModelRegistry over a real ModelStore, on each engine (an SQLite file, a
// database of a throwaway PostgreSQL server): residency, eviction, corrupt
// versions, removal during a load, one load per user however many Predicts
// ask at once, and every field of a version's meta stored and read back;
// and replicas sharing a PostgreSQL store: a
// version trained or deleted by one is what the others serve within a
// second, and one user is trained by one replica at a time.
#include "services/personalization/model_registry.h"

#include <iostream>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/testing/postgres_server.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"
#include "tests/storage/both_engines.h"

namespace taaco {
namespace {

class ModelRegistryTest : public ::testing::TestWithParam<SqlDialect> {
 protected:
  void SetUp() override {
    absl::StatusOr<std::string> spec =
        testing::StoreSpecFor(GetParam(), directory_.File("models.db"));
    ASSERT_TRUE(spec.ok()) << spec.status();
    auto store = ModelStore::Open(*spec);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    const testing::SyntheticUser user = testing::MakeSyntheticUser();
    ModelConfig config;
    config.ff_width = 16;
    auto trainer = ModelTrainer::Create(config, user.vocabulary, embedder_);
    ASSERT_TRUE(trainer.ok()) << trainer.status();
    blob_ = (*trainer)->Serialize();
  }

  int64_t Put(const std::string& user_id, std::string blob = "") {
    ModelRecord record;
    record.blob = blob.empty() ? blob_ : blob;
    record.meta.feedback_count = 3;
    absl::StatusOr<ModelMeta> stored = store_->Put(user_id, record);
    EXPECT_TRUE(stored.ok()) << stored.status();
    return stored.ok() ? stored->version : 0;
  }

  testing::ScratchDirectory directory_;
  HashedNgramEmbedder embedder_;
  std::unique_ptr<ModelStore> store_;
  std::string blob_;
};

TAACO_INSTANTIATE_ON_BOTH_ENGINES(ModelRegistryTest);

TEST_P(ModelRegistryTest, EveryMetaFieldIsStoredAndReadBack) {
  EXPECT_EQ(store_->shared(), GetParam() == SqlDialect::kPostgres);
  ModelRecord record;
  record.blob = blob_;
  record.meta.feedback_count = 41;
  record.meta.datapoints = 123;
  record.meta.train_loss = 0.12345678901234567;  // every digit kept
  record.meta.train_accuracy = 2.0 / 3.0;
  record.meta.trained_unix_ms = 1798000000123;
  record.meta.config = "layers=2 heads=4";
  record.meta.trained_from = "00ff00ff00ff00ff";
  record.meta.replay = {.points = 40, .correct = 37, .prohibited = 1};
  record.meta.new_prohibited = 0;
  record.meta.baseline = "prior version 3";
  record.meta.baseline_replay = {.points = 40, .correct = 30, .prohibited = 2};
  absl::StatusOr<ModelMeta> stored = store_->Put("u1", record);
  ASSERT_TRUE(stored.ok()) << stored.status();
  const absl::StatusOr<int64_t> version = stored->version;
  absl::StatusOr<std::optional<ModelMeta>> meta = store_->LatestMeta("u1");
  ASSERT_TRUE(meta.ok()) << meta.status();
  ASSERT_TRUE(meta->has_value());
  absl::StatusOr<std::optional<ModelRecord>> full = store_->Serving("u1");
  ASSERT_TRUE(full.ok() && full->has_value());
  EXPECT_EQ((*full)->blob, blob_);
  for (const ModelMeta& read : {**meta, (*full)->meta}) {
    EXPECT_EQ(read.version, *version);
    EXPECT_EQ(read.feedback_count, 41);
    EXPECT_EQ(read.datapoints, 123);
    EXPECT_EQ(read.train_loss, record.meta.train_loss);
    EXPECT_EQ(read.train_accuracy, record.meta.train_accuracy);
    EXPECT_EQ(read.trained_unix_ms, record.meta.trained_unix_ms);
    EXPECT_EQ(read.config, record.meta.config);
    EXPECT_EQ(read.trained_from, record.meta.trained_from);
    EXPECT_TRUE(read.promoted);
    EXPECT_EQ(read.replay.points, 40);
    EXPECT_EQ(read.replay.correct, 37);
    EXPECT_EQ(read.replay.prohibited, 1);
    EXPECT_EQ(read.baseline, "prior version 3");
    EXPECT_EQ(read.baseline_replay.points, 40);
    EXPECT_EQ(read.baseline_replay.correct, 30);
    EXPECT_EQ(read.baseline_replay.prohibited, 2);
  }
  EXPECT_FALSE(store_->LatestMeta("nobody")->has_value());
  EXPECT_EQ(store_->ServingOf("u1")->version, *version);
  EXPECT_FALSE(store_->ServingOf("u1")->pinned);
}

TEST_P(ModelRegistryTest, ARejectedVersionIsKeptButNotServed) {
  ModelRegistry registry(store_.get(), 10);
  const int64_t good = Put("u1");
  ModelRecord record;
  record.blob = blob_;
  record.meta.promoted = false;
  record.meta.rejection_reason = "worse on the replay";
  absl::StatusOr<ModelMeta> rejected = store_->Put("u1", record);
  ASSERT_TRUE(rejected.ok()) << rejected.status();
  EXPECT_FALSE(rejected->promoted);
  EXPECT_EQ(store_->ServingOf("u1")->version, good);
  auto served = registry.Get("u1");
  ASSERT_TRUE(served.ok()) << served.status();
  EXPECT_EQ((*served)->meta.version, good);
  // The newest stored is the rejected one, with its reason.
  EXPECT_EQ((*store_->LatestMeta("u1"))->version, rejected->version);
  EXPECT_EQ((*store_->LatestMeta("u1"))->rejection_reason,
            "worse on the replay");
}

TEST_P(ModelRegistryTest, APinnedVersionServesUntilUnpinnedAndIsNeverPruned) {
  ModelRegistry registry(store_.get(), 10);
  const int64_t first = Put("u1");
  Put("u1");
  ASSERT_TRUE(store_->Serve("u1", first, /*pinned=*/true).ok());
  EXPECT_TRUE(store_->ServingOf("u1")->pinned);
  // Trainings while pinned are kept, not served, saying why.
  for (int i = 0; i < ModelStore::kDefaultVersionsKept + 3; ++i) {
    ModelRecord record;
    record.blob = blob_;
    absl::StatusOr<ModelMeta> stored = store_->Put("u1", record);
    ASSERT_TRUE(stored.ok()) << stored.status();
    EXPECT_FALSE(stored->promoted);
    EXPECT_EQ(stored->rejection_reason, ModelStore::kPinnedReason);
  }
  EXPECT_EQ(store_->ServingOf("u1")->version, first);
  auto versions = store_->Versions("u1");
  ASSERT_TRUE(versions.ok()) << versions.status();
  // The newest kept, and the pinned one however old.
  ASSERT_EQ(versions->size(), ModelStore::kDefaultVersionsKept + 1);
  EXPECT_EQ(versions->back().version, first);
  auto served = registry.Get("u1");
  ASSERT_TRUE(served.ok());
  EXPECT_EQ((*served)->meta.version, first);
  // Unpinned, the next promoted version serves.
  ASSERT_TRUE(store_->Unpin("u1").ok());
  EXPECT_FALSE(store_->ServingOf("u1")->pinned);
  const int64_t next = Put("u1");
  EXPECT_EQ(store_->ServingOf("u1")->version, next);
  // Serving what is not stored: NOT_FOUND, nothing changed.
  EXPECT_TRUE(absl::IsNotFound(store_->Serve("u1", 999, true)));
  EXPECT_EQ(store_->ServingOf("u1")->version, next);
  EXPECT_FALSE(store_->ServingOf("u1")->pinned);
}

TEST_P(ModelRegistryTest, LoadsOnceThenServesFromMemory) {
  ModelRegistry registry(store_.get(), 10);
  const int64_t version = Put("u1");
  auto first = registry.Get("u1");
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->meta.version, version);
  EXPECT_EQ((*first)->meta.feedback_count, 3);
  auto second = registry.Get("u1");
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(first->get(), second->get());
  EXPECT_EQ(registry.loads(), 1u);
  EXPECT_EQ(registry.Get("nobody").status().code(),
            absl::StatusCode::kNotFound);
}

TEST_P(ModelRegistryTest, ConcurrentFirstGetsShareOneLoad) {
  for (int round = 0; round < 5; ++round) {
    ModelRegistry registry(store_.get(), 10);
    const std::string user = absl::StrCat("u", round);
    Put(user);
    constexpr int kThreads = 8;
    std::vector<const ServingModel*> seen(kThreads);
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        auto model = registry.Get(user);
        ASSERT_TRUE(model.ok()) << model.status();
        seen[t] = model->get();
      });
    }
    for (std::thread& thread : threads) thread.join();
    EXPECT_EQ(registry.loads(), 1u);
    for (const ServingModel* model : seen) EXPECT_EQ(model, seen[0]);
  }
}

TEST_P(ModelRegistryTest, EvictsTheLeastRecentlyUsedBeyondCapacity) {
  ModelRegistry registry(store_.get(), 2);
  for (const char* user : {"a", "b", "c"}) Put(user);
  ASSERT_TRUE(registry.Get("a").ok());
  ASSERT_TRUE(registry.Get("b").ok());
  ASSERT_TRUE(registry.Get("a").ok());  // b is now the least recent
  ASSERT_TRUE(registry.Get("c").ok());  // evicts b
  EXPECT_EQ(registry.loads(), 3u);
  ASSERT_TRUE(registry.Get("a").ok());
  EXPECT_EQ(registry.loads(), 3u);
  ASSERT_TRUE(registry.Get("b").ok());
  EXPECT_EQ(registry.loads(), 4u);
}

TEST_P(ModelRegistryTest, ACorruptNewestVersionGivesWayToTheOneBefore) {
  std::vector<std::string> reported;
  ModelRegistry registry(store_.get(), 10, [&](const std::string& user_id) {
    reported.push_back(user_id);
  });
  const int64_t good = Put("u1");
  std::string corrupt = blob_;
  corrupt[corrupt.size() / 2] ^= 0x01;
  Put("u1", corrupt);
  auto model = registry.Get("u1");
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ((*model)->meta.version, good);
  EXPECT_TRUE((*model)->meta.older_than_stored);
  EXPECT_EQ(reported, std::vector<std::string>{"u1"});

  // Nothing loadable at all: DATA_LOSS, not NOT_FOUND.
  Put("u2", corrupt);
  EXPECT_EQ(registry.Get("u2").status().code(), absl::StatusCode::kDataLoss);
}

TEST_P(ModelRegistryTest, InstallReplacesAndRemoveForgets) {
  ModelRegistry registry(store_.get(), 10);
  Put("u1");
  auto loaded = registry.Get("u1");
  ASSERT_TRUE(loaded.ok());
  auto served = ServedModel::Load(blob_, nullptr);
  ASSERT_TRUE(served.ok());
  ModelMeta meta;
  meta.version = 99;
  registry.Install("u1",
                   std::make_shared<ServingModel>(*std::move(served), meta));
  EXPECT_EQ((*registry.Get("u1"))->meta.version, 99);
  ASSERT_TRUE(store_->DeleteAll("u1").ok());
  registry.Remove("u1");
  EXPECT_EQ(registry.Get("u1").status().code(), absl::StatusCode::kNotFound);
}

// Two stores on one PostgreSQL database are two replicas.
class ModelRegistryReplicasTest : public ModelRegistryTest {};
TAACO_INSTANTIATE_ON_POSTGRES(ModelRegistryReplicasTest);

TEST_P(ModelRegistryReplicasTest, ServeWhatAnyOfThemStored) {
  absl::StatusOr<std::string> url = testing::NewDatabaseOnSharedServer();
  ASSERT_TRUE(url.ok()) << url.status();
  auto store_a = ModelStore::Open(*url);
  auto store_b = ModelStore::Open(*url);
  ASSERT_TRUE(store_a.ok() && store_b.ok());
  EXPECT_TRUE((*store_a)->shared());
  ModelRegistry replica_a(store_a->get(), 10);
  ModelRegistry replica_b(store_b->get(), 10);
  ModelRecord record;
  record.blob = blob_;
  record.meta.train_loss = 0.12345678901234567;  // every digit kept
  ASSERT_TRUE((*store_a)->Put("u1", record).ok());
  auto first = replica_b.Get("u1");
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->meta.version, 1);
  EXPECT_EQ((*first)->meta.train_loss, record.meta.train_loss);

  // A retrain on replica A: B serves version 2 within a second.
  ASSERT_TRUE((*store_a)->Put("u1", record).ok());
  const absl::Time stored = absl::Now();
  int64_t served = 0;
  while (absl::Now() - stored < absl::Seconds(5)) {
    auto model = replica_b.Get("u1");
    ASSERT_TRUE(model.ok()) << model.status();
    served = (*model)->meta.version;
    if (served == 2) break;
    absl::SleepFor(absl::Milliseconds(10));
  }
  const absl::Duration propagation = absl::Now() - stored;
  EXPECT_EQ(served, 2);
  EXPECT_LT(propagation, absl::Seconds(1)) << propagation;
  std::cout << "new version reached the other replica after "
            << absl::ToDoubleMilliseconds(propagation) << " ms\n";

  // Rolled back to version 1 on A (as RollbackModel does): B serves it
  // within the refresh interval, though it is the older one.
  ASSERT_TRUE((*store_a)->Serve("u1", 1, /*pinned=*/true).ok());
  const absl::Time rolled_back = absl::Now();
  while (absl::Now() - rolled_back < absl::Seconds(5)) {
    auto model = replica_b.Get("u1");
    ASSERT_TRUE(model.ok()) << model.status();
    served = (*model)->meta.version;
    if (served == 1) break;
    absl::SleepFor(absl::Milliseconds(10));
  }
  const absl::Duration rollback_propagation = absl::Now() - rolled_back;
  EXPECT_EQ(served, 1);
  EXPECT_LT(rollback_propagation, absl::Seconds(1)) << rollback_propagation;
  std::cout << "rollback reached the other replica after "
            << absl::ToDoubleMilliseconds(rollback_propagation) << " ms\n";

  // Deleted on A: B stops answering within a second.
  ASSERT_TRUE((*store_a)->DeleteAll("u1").ok());
  const absl::Time deleted = absl::Now();
  absl::StatusCode code = absl::StatusCode::kOk;
  while (absl::Now() - deleted < absl::Seconds(5)) {
    code = replica_b.Get("u1").status().code();
    if (code == absl::StatusCode::kNotFound) break;
    absl::SleepFor(absl::Milliseconds(10));
  }
  EXPECT_EQ(code, absl::StatusCode::kNotFound);
  EXPECT_LT(absl::Now() - deleted, absl::Seconds(1));

  // One trainer per user across replicas; a dead one's lease goes with it.
  ASSERT_TRUE(*(*store_a)->TryTrainingLease("u2"));
  EXPECT_FALSE(*(*store_b)->TryTrainingLease("u2"));
  EXPECT_TRUE(*(*store_b)->TryTrainingLease("u3"));
  (*store_a)->ReleaseTrainingLease("u2");
  EXPECT_TRUE(*(*store_b)->TryTrainingLease("u2"));
  (*store_b)->ReleaseTrainingLease("u2");
  ASSERT_TRUE(*(*store_a)->TryTrainingLease("u4"));
  store_a->reset();
  bool taken = false;
  for (const absl::Time until = absl::Now() + absl::Seconds(10);
       !taken && absl::Now() < until; absl::SleepFor(absl::Milliseconds(20))) {
    taken = *(*store_b)->TryTrainingLease("u4");
  }
  EXPECT_TRUE(taken);
}

}  // namespace
}  // namespace taaco
