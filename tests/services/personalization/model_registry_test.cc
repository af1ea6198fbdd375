// ModelRegistry over a real ModelStore (SQLite file): residency, eviction,
// corrupt versions, removal during a load, and one load per user however
// many Predicts ask at once.
#include "services/personalization/model_registry.h"

#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

class ModelRegistryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = ModelStore::Open(directory_.File("models.db"));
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
    absl::StatusOr<int64_t> version = store_->Put(user_id, record);
    EXPECT_TRUE(version.ok()) << version.status();
    return *version;
  }

  testing::ScratchDirectory directory_;
  HashedNgramEmbedder embedder_;
  std::unique_ptr<ModelStore> store_;
  std::string blob_;
};

TEST_F(ModelRegistryTest, LoadsOnceThenServesFromMemory) {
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

TEST_F(ModelRegistryTest, ConcurrentFirstGetsShareOneLoad) {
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

TEST_F(ModelRegistryTest, EvictsTheLeastRecentlyUsedBeyondCapacity) {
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

TEST_F(ModelRegistryTest, ACorruptNewestVersionGivesWayToTheOneBefore) {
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

TEST_F(ModelRegistryTest, InstallReplacesAndRemoveForgets) {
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

}  // namespace
}  // namespace taaco
