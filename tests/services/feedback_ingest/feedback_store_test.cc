// FeedbackStore on a real SQLite file: the per-user sequence, which is also
// ListFeedback's page token, and consent to the population prior.
#include "services/feedback_ingest/feedback_store.h"

#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/storage/sqlite_database.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {"is sharp"};
  vocabulary.state_variables = {"user is asleep"};
  return vocabulary;
}

v1::SubmitFeedbackRequest Submission(const std::string& user,
                                     const std::string& request_id) {
  v1::SubmitFeedbackRequest request;
  request.set_user_id(user);
  request.set_client_request_id(request_id);
  v1::Task* task = request.mutable_task();
  task->set_action(absl::StrCat("task ", request_id));
  task->set_activity("tidying up");
  task->add_objects("knife");
  task->add_locations("kitchen");
  request.add_preferences()->set_adaptation(v1::ADAPTATION_DO_NOW);
  return request;
}

class FeedbackStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ =
        std::filesystem::temp_directory_path() /
        absl::StrCat(
            "feedback_store_test_", getpid(), "_",
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(directory_);
    path_ = (directory_ / "feedback.db").string();
  }
  void TearDown() override { std::filesystem::remove_all(directory_); }

  std::unique_ptr<FeedbackStore> Open() {
    absl::StatusOr<std::unique_ptr<FeedbackStore>> store =
        FeedbackStore::Open(path_, SmallVocabulary());
    EXPECT_TRUE(store.ok()) << store.status();
    return store.ok() ? std::move(*store) : nullptr;
  }

  static FeedbackStore::SubmitResult Submit(FeedbackStore& store,
                                            const std::string& user,
                                            const std::string& request_id) {
    FeedbackStore::WriteJob job;
    job.user_id = user;
    job.submissions.push_back(Submission(user, request_id));
    absl::StatusOr<FeedbackStore::WriteResult> result =
        store.Write(std::move(job));
    EXPECT_TRUE(result.ok()) << result.status();
    return result.ok() ? result->submissions.at(0)
                       : FeedbackStore::SubmitResult{};
  }

  std::filesystem::path directory_;
  std::string path_;
};

TEST_F(FeedbackStoreTest, DeletingTheNewestRecordDoesNotReuseItsSequence) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(Submit(*store, "ada", "a").sequence, 1);
  EXPECT_EQ(Submit(*store, "ada", "b").sequence, 2);
  const FeedbackStore::SubmitResult newest = Submit(*store, "ada", "c");
  EXPECT_EQ(newest.sequence, 3);
  // Another user's numbering is their own.
  EXPECT_EQ(Submit(*store, "bo", "a").sequence, 1);

  // An app has listed up to 3 (its page token), then 3 is withdrawn.
  ASSERT_TRUE(store->Delete("ada", newest.feedback_id).ok());
  const FeedbackStore::SubmitResult next = Submit(*store, "ada", "d");
  EXPECT_EQ(next.sequence, 4);
  absl::StatusOr<std::vector<v1::Feedback>> after =
      store->List("ada", /*after=*/3, /*limit=*/10);
  ASSERT_TRUE(after.ok()) << after.status();
  ASSERT_EQ(after->size(), 1u);
  EXPECT_EQ((*after)[0].feedback_id(), next.feedback_id);

  // And across a restart.
  store.reset();
  store = Open();
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(Submit(*store, "ada", "e").sequence, 5);
}

TEST_F(FeedbackStoreTest, AUserWhoWithdrewStartsAgainFromOne) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  Submit(*store, "ada", "a");
  Submit(*store, "ada", "b");
  absl::StatusOr<FeedbackStore::DeletedUser> deleted = store->DeleteUser("ada");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(deleted->feedback_deleted, 2);
  EXPECT_EQ(Submit(*store, "ada", "c").sequence, 1);
}

// A file written before the sequence table existed (schema version 1)
// continues its users' numbering after the upgrade.
TEST_F(FeedbackStoreTest, UpgradedFilesContinueEachUsersNumbering) {
  {
    // A frozen copy of the store's first migration, on purpose: it must
    // stay what version-1 files hold when the store's schema moves on.
    const std::vector<std::string> version_one = {
        "CREATE TABLE users ("
        "  user_id TEXT PRIMARY KEY, vocabulary BLOB NOT NULL);"
        "CREATE TABLE feedback ("
        "  feedback_id TEXT PRIMARY KEY, user_id TEXT NOT NULL,"
        "  client_request_id TEXT NOT NULL, sequence INTEGER NOT NULL,"
        "  record BLOB NOT NULL, received_unix_ms INTEGER NOT NULL,"
        "  UNIQUE (user_id, client_request_id));"
        "CREATE INDEX feedback_by_user ON feedback (user_id, sequence);"
        "CREATE TABLE retrain_outbox ("
        "  user_id TEXT PRIMARY KEY, generation INTEGER NOT NULL,"
        "  requested_unix_ms INTEGER NOT NULL);"};
    absl::StatusOr<std::unique_ptr<SqliteDatabase>> old =
        SqliteDatabase::Open(path_, version_one);
    ASSERT_TRUE(old.ok()) << old.status();
    for (int sequence : {1, 2, 7}) {
      v1::Feedback record;
      record.set_feedback_id(absl::StrCat("fb_old_", sequence));
      record.set_user_id("ada");
      record.set_client_request_id(absl::StrCat("old-", sequence));
      record.set_sequence(sequence);
      absl::StatusOr<SqliteStatement> insert = (*old)->Prepare(
          "INSERT INTO feedback (feedback_id, user_id, client_request_id,"
          " sequence, record, received_unix_ms) VALUES (?1, ?2, ?3, ?4, ?5, "
          "0)");
      ASSERT_TRUE(insert.ok()) << insert.status();
      insert->Bind(1, record.feedback_id())
          .Bind(2, record.user_id())
          .Bind(3, record.client_request_id())
          .Bind(4, int64_t{sequence})
          .BindBlob(5, record.SerializeAsString());
      ASSERT_TRUE(insert->Run().ok());
    }
  }
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(Submit(*store, "ada", "new").sequence, 8);
  EXPECT_EQ(Submit(*store, "bo", "new").sequence, 1);
  absl::StatusOr<std::vector<v1::Feedback>> all =
      store->List("ada", /*after=*/0, /*limit=*/10);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), 4u);
}

FeedbackStore::WriteJob ConsentJob(const std::string& user, bool contribute) {
  FeedbackStore::WriteJob job;
  job.user_id = user;
  job.prior_consent = contribute;
  return job;
}

TEST_F(FeedbackStoreTest, ConsentIsDurableListedInIdOrderAndGoesWithTheUser) {
  {
    std::unique_ptr<FeedbackStore> store = Open();
    ASSERT_NE(store, nullptr);
    for (const char* user : {"c", "a", "b"}) {
      ASSERT_TRUE(store->Write(ConsentJob(user, true)).ok());
    }
    ASSERT_TRUE(store->Write(ConsentJob("b", false)).ok());
    Submit(*store, "a", "r1");
  }
  std::unique_ptr<FeedbackStore> store = Open();  // reopened: committed
  ASSERT_NE(store, nullptr);
  absl::StatusOr<std::vector<std::string>> all =
      store->ListPriorContributors("", 10);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(*all, (std::vector<std::string>{"a", "c"}));
  absl::StatusOr<std::vector<std::string>> after_a =
      store->ListPriorContributors("a", 10);
  ASSERT_TRUE(after_a.ok());
  EXPECT_EQ(*after_a, std::vector<std::string>{"c"});
  absl::StatusOr<FeedbackStore::PriorConsent> revoked =
      store->GetPriorConsent("b");
  ASSERT_TRUE(revoked.ok());
  EXPECT_FALSE(revoked->contribute);
  EXPECT_GT(revoked->updated_unix_ms, 0);

  ASSERT_TRUE(store->DeleteUser("a").ok());
  absl::StatusOr<FeedbackStore::PriorConsent> gone =
      store->GetPriorConsent("a");
  ASSERT_TRUE(gone.ok());
  EXPECT_FALSE(gone->contribute);
  EXPECT_EQ(gone->updated_unix_ms, 0);
  EXPECT_EQ(*store->ListPriorContributors("", 10),
            std::vector<std::string>{"c"});
}

// Consent given with feedback (ImportPersona) commits with it or not at all.
TEST_F(FeedbackStoreTest, ConsentInAFailedJobIsNotStored) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  FeedbackStore::WriteJob job = ConsentJob("u", true);
  job.submissions.push_back(Submission("u", "r1"));
  for (int i = 0; i < 300; ++i) {  // past the vocabulary's concept limit
    v1::ConceptDefinition definition;
    definition.set_component_type(v1::COMPONENT_TYPE_OBJECT);
    definition.set_concept_text(absl::StrCat("is kind ", i));
    job.add_concepts.push_back(definition);
  }
  EXPECT_EQ(store->Write(std::move(job)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(store->GetPriorConsent("u")->contribute);
  EXPECT_TRUE(store->ListPriorContributors("", 10)->empty());
  EXPECT_TRUE(store->List("u", 0, 10)->empty());
}

}  // namespace
}  // namespace taaco
