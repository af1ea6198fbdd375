// ModelStore on each engine: versions numbered per user, which one serves
// (promoted, pinned by a rollback, the fallback below a corrupt one), how
// many are kept, and deletion.
#include "services/personalization/model_store.h"

#include <memory>
#include <string>
#include <vector>

#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/storage/both_engines.h"

namespace taaco {
namespace {

constexpr char kUser[] = "grandma";

ModelRecord Model(const std::string& blob, bool promoted = true) {
  ModelRecord record;
  record.blob = blob;
  record.meta.feedback_count = 3;
  record.meta.promoted = promoted;
  if (!promoted) record.meta.rejection_reason = "worse on the replay";
  return record;
}

class ModelStoreTest : public ::testing::TestWithParam<SqlDialect> {
 protected:
  std::unique_ptr<ModelStore> Open(int versions_kept = 5) {
    absl::StatusOr<std::string> spec =
        testing::StoreSpecFor(GetParam(), directory_.File("models.db"));
    EXPECT_TRUE(spec.ok()) << spec.status();
    if (!spec.ok()) return nullptr;
    absl::StatusOr<std::unique_ptr<ModelStore>> store =
        ModelStore::Open(*spec, versions_kept);
    EXPECT_TRUE(store.ok()) << store.status();
    return store.ok() ? *std::move(store) : nullptr;
  }

  static int64_t Put(ModelStore& store, const ModelRecord& record,
                     const std::string& user = kUser) {
    absl::StatusOr<ModelMeta> stored = store.Put(user, record);
    EXPECT_TRUE(stored.ok()) << stored.status();
    return stored.ok() ? stored->version : -1;
  }

  static std::string ServingBlob(ModelStore& store) {
    absl::StatusOr<std::optional<ModelRecord>> serving = store.Serving(kUser);
    EXPECT_TRUE(serving.ok()) << serving.status();
    if (!serving.ok() || !serving->has_value()) return "";
    return (*serving)->blob;
  }

  static std::vector<int64_t> StoredVersions(ModelStore& store) {
    std::vector<int64_t> versions;
    absl::StatusOr<std::vector<ModelMeta>> metas = store.Versions(kUser);
    EXPECT_TRUE(metas.ok()) << metas.status();
    if (!metas.ok()) return versions;
    for (const ModelMeta& meta : *metas) {
      versions.push_back(meta.version);
    }
    return versions;
  }

  testing::ScratchDirectory directory_;
};

TEST_P(ModelStoreTest, VersionsCountPerUserAndTheNewestPromotedOneServes) {
  std::unique_ptr<ModelStore> store = Open();
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(ServingBlob(*store), "");
  EXPECT_EQ(Put(*store, Model("first")), 1);
  EXPECT_EQ(Put(*store, Model("second")), 2);
  EXPECT_EQ(Put(*store, Model("other's first"), "grandpa"), 1);
  EXPECT_EQ(ServingBlob(*store), "second");
  EXPECT_EQ(store->ServingOf(kUser)->version, 2);
  EXPECT_FALSE(store->ServingOf(kUser)->pinned);
  EXPECT_EQ(StoredVersions(*store), (std::vector<int64_t>{2, 1}));
}

TEST_P(ModelStoreTest, ARejectedVersionIsKeptButNeverServes) {
  std::unique_ptr<ModelStore> store = Open();
  ASSERT_NE(store, nullptr);
  Put(*store, Model("good"));
  EXPECT_EQ(Put(*store, Model("worse", /*promoted=*/false)), 2);
  EXPECT_EQ(ServingBlob(*store), "good");
  absl::StatusOr<std::optional<ModelMeta>> latest = store->LatestMeta(kUser);
  ASSERT_TRUE(latest.ok() && latest->has_value());
  EXPECT_EQ((*latest)->version, 2);
  EXPECT_FALSE((*latest)->promoted);
  EXPECT_EQ((*latest)->rejection_reason, "worse on the replay");
}

TEST_P(ModelStoreTest, ARollbackPinsTheServingVersionUntilUnpinned) {
  std::unique_ptr<ModelStore> store = Open();
  ASSERT_NE(store, nullptr);
  Put(*store, Model("v1"));
  Put(*store, Model("v2"));
  ASSERT_TRUE(store->Serve(kUser, 1, /*pinned=*/true).ok());
  EXPECT_EQ(ServingBlob(*store), "v1");
  // A promoted training while pinned is stored, saying why it waits.
  absl::StatusOr<ModelMeta> while_pinned = store->Put(kUser, Model("v3"));
  ASSERT_TRUE(while_pinned.ok()) << while_pinned.status();
  EXPECT_FALSE(while_pinned->promoted);
  EXPECT_EQ(while_pinned->rejection_reason, ModelStore::kPinnedReason);
  EXPECT_EQ(ServingBlob(*store), "v1");
  ASSERT_TRUE(store->Unpin(kUser).ok());
  EXPECT_FALSE(store->ServingOf(kUser)->pinned);
  Put(*store, Model("v4"));
  EXPECT_EQ(ServingBlob(*store), "v4");
  EXPECT_EQ(store->Serve(kUser, 99, false).code(), absl::StatusCode::kNotFound);
}

TEST_P(ModelStoreTest, TheNewestVersionsAreKeptAndTheServingOneWhateverItsAge) {
  std::unique_ptr<ModelStore> store = Open(/*versions_kept=*/2);
  ASSERT_NE(store, nullptr);
  Put(*store, Model("v1"));
  ASSERT_TRUE(store->Serve(kUser, 1, /*pinned=*/true).ok());
  for (int i = 2; i <= 5; ++i) Put(*store, Model("later"));
  EXPECT_EQ(StoredVersions(*store), (std::vector<int64_t>{5, 4, 1}));
  EXPECT_EQ(ServingBlob(*store), "v1");
}

TEST_P(ModelStoreTest, BelowACorruptServingVersionTheNewestPromotedOneServes) {
  std::unique_ptr<ModelStore> store = Open();
  ASSERT_NE(store, nullptr);
  Put(*store, Model("v1"));
  Put(*store, Model("v2 rejected", /*promoted=*/false));
  Put(*store, Model("v3"));
  absl::StatusOr<std::optional<ModelRecord>> fallback =
      store->Serving(kUser, /*below=*/3);
  ASSERT_TRUE(fallback.ok() && fallback->has_value());
  EXPECT_EQ((*fallback)->blob, "v1");
  absl::StatusOr<std::optional<ModelRecord>> none =
      store->Serving(kUser, /*below=*/1);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
}

TEST_P(ModelStoreTest, ReplaceAndDeleteAllLeaveNoOlderVersion) {
  std::unique_ptr<ModelStore> store = Open();
  ASSERT_NE(store, nullptr);
  Put(*store, Model("v1"));
  Put(*store, Model("v2"));
  absl::StatusOr<int64_t> replaced = store->Replace(kUser, Model("fresh"));
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  EXPECT_EQ(StoredVersions(*store), (std::vector<int64_t>{*replaced}));
  EXPECT_EQ(ServingBlob(*store), "fresh");
  Put(*store, Model("grandpa's"), "grandpa");
  absl::StatusOr<int> deleted = store->DeleteAll(kUser);
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 1);
  EXPECT_TRUE(StoredVersions(*store).empty());
  EXPECT_EQ(ServingBlob(*store), "");
  EXPECT_EQ(store->ServingOf(kUser)->version, 0);
  EXPECT_EQ(store->ServingOf("grandpa")->version, 1);
}

TAACO_INSTANTIATE_ON_BOTH_ENGINES(ModelStoreTest);

}  // namespace
}  // namespace taaco
