// FeedbackStore on a real SQLite file and on a throwaway PostgreSQL server:
// the per-user sequence, which is also ListFeedback's page token, consent
// to the population prior, and stores sharing PostgreSQL as replicas.
#include "services/feedback_ingest/feedback_store.h"

#include <atomic>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/clock.h"
#include "common/storage/sqlite_database.h"
#include "common/storage/sqlite_statement.h"
#include "common/testing/postgres_server.h"
#include "gtest/gtest.h"
#include "services/feedback_ingest/retrain_scheduler.h"
#include "tests/storage/both_engines.h"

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

// A store in a fresh SQLite file.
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
    spec_ = path_;
  }
  void TearDown() override { std::filesystem::remove_all(directory_); }

  std::unique_ptr<FeedbackStore> Open() {
    absl::StatusOr<std::unique_ptr<FeedbackStore>> store =
        FeedbackStore::Open(spec_, SmallVocabulary());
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
  std::string spec_;  // what Open opens
};

// The same store on each engine: an SQLite file, and a fresh database of a
// throwaway PostgreSQL server (one server for the test process).
class FeedbackStoreEngineTest
    : public FeedbackStoreTest,
      public ::testing::WithParamInterface<SqlDialect> {
 protected:
  void SetUp() override {
    FeedbackStoreTest::SetUp();
    absl::StatusOr<std::string> spec = testing::StoreSpecFor(GetParam(), path_);
    ASSERT_TRUE(spec.ok()) << spec.status();
    spec_ = *spec;
  }
};

TAACO_INSTANTIATE_ON_BOTH_ENGINES(FeedbackStoreEngineTest);

TEST_P(FeedbackStoreEngineTest,
       DeletingTheNewestRecordDoesNotReuseItsSequence) {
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

// A retry (the same id, the same feedback) is acknowledged as a repeat; the
// same id with other feedback is refused with the id named, and nothing of
// it is stored, whether the first was stored before or in the same job.
TEST_P(FeedbackStoreEngineTest, AReusedRequestIdWithOtherFeedbackIsRefused) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  const FeedbackStore::SubmitResult original = Submit(*store, "ada", "r1");
  ASSERT_FALSE(original.duplicate);
  FeedbackStore::WriteJob again;
  again.user_id = "ada";
  again.submissions.push_back(Submission("ada", "r1"));
  absl::StatusOr<FeedbackStore::WriteResult> repeated =
      store->Write(std::move(again));
  ASSERT_TRUE(repeated.ok()) << repeated.status();
  EXPECT_TRUE(repeated->submissions.at(0).duplicate);
  EXPECT_EQ(repeated->submissions.at(0).feedback_id, original.feedback_id);

  v1::SubmitFeedbackRequest changed = Submission("ada", "r1");
  changed.mutable_preferences(0)->set_adaptation(v1::ADAPTATION_NO_ACTION);
  FeedbackStore::WriteJob other;
  other.user_id = "ada";
  other.submissions.push_back(changed);
  const absl::Status refused = store->Write(std::move(other)).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_TRUE(absl::StartsWith(refused.message(), "client_request_id: \"r1\""))
      << refused;

  // Within one job: the second use of an id with another body fails the
  // job, the first is not stored either.
  FeedbackStore::WriteJob both;
  both.user_id = "ada";
  both.submissions.push_back(Submission("ada", "r2"));
  v1::SubmitFeedbackRequest r2_changed = Submission("ada", "r2");
  r2_changed.mutable_task()->add_objects("fork");
  both.submissions.push_back(r2_changed);
  EXPECT_EQ(store->Write(std::move(both)).status().code(),
            absl::StatusCode::kAlreadyExists);

  absl::StatusOr<std::vector<v1::Feedback>> records = store->List("ada", 0, 10);
  ASSERT_TRUE(records.ok()) << records.status();
  ASSERT_EQ(records->size(), 1u);
  EXPECT_EQ((*records)[0].preferences(0).adaptation(), v1::ADAPTATION_DO_NOW);
}

TEST_P(FeedbackStoreEngineTest, AUserWhoWithdrewStartsAgainFromOne) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  Submit(*store, "ada", "a");
  Submit(*store, "ada", "b");
  absl::StatusOr<FeedbackStore::DeletedUser> deleted = store->DeleteUser("ada");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(deleted->feedback_deleted, 2);
  EXPECT_EQ(Submit(*store, "ada", "c").sequence, 1);
}

// (SQLite only: PostgreSQL databases start at the current schema.)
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

TEST_P(FeedbackStoreEngineTest,
       ConsentIsDurableListedInIdOrderAndGoesWithTheUser) {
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
TEST_P(FeedbackStoreEngineTest, ConsentInAFailedJobIsNotStored) {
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

v1::ConceptRef HeavyKnife() {
  v1::ConceptRef explanation;
  explanation.set_component_type(v1::COMPONENT_TYPE_OBJECT);
  explanation.set_component("knife");
  explanation.set_concept_text("is heavy");
  return explanation;
}

// The writer checks a submission against the vocabulary it commits with,
// including concepts an earlier submission of the same job adds.
TEST_P(FeedbackStoreEngineTest,
       SubmissionsAreCheckedAgainstTheStoredVocabulary) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  v1::SubmitFeedbackRequest uses_heavy = Submission("ada", "uses");
  *uses_heavy.mutable_preferences(0)->add_explanations() = HeavyKnife();
  FeedbackStore::WriteJob alone;
  alone.user_id = "ada";
  alone.submissions.push_back(uses_heavy);
  const absl::Status unknown = store->Write(std::move(alone)).status();
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(unknown.message(),
                               "preferences[0].explanations[0].concept_text"))
      << unknown;
  EXPECT_TRUE(store->List("ada", 0, 10)->empty());

  FeedbackStore::WriteJob together;
  together.user_id = "ada";
  v1::SubmitFeedbackRequest adds_heavy = Submission("ada", "adds");
  v1::ConceptDefinition* heavy = adds_heavy.add_new_concepts();
  heavy->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  heavy->set_concept_text("  is heavy ");
  together.submissions.push_back(adds_heavy);
  together.submissions.push_back(uses_heavy);
  absl::StatusOr<FeedbackStore::WriteResult> stored =
      store->Write(std::move(together));
  ASSERT_TRUE(stored.ok()) << stored.status();
  ASSERT_EQ(stored->submissions.size(), 2u);
  EXPECT_FALSE(stored->submissions[1].duplicate);
  absl::StatusOr<std::vector<v1::Feedback>> records = store->List("ada", 0, 10);
  ASSERT_TRUE(records.ok()) << records.status();
  ASSERT_EQ(records->size(), 2u);
  // Stored in canonical form: the definition trimmed.
  EXPECT_EQ((*records)[0].new_concepts(0).concept_text(), "is heavy");
  EXPECT_EQ((*records)[1].preferences(0).explanations(0).concept_text(),
            "is heavy");
  EXPECT_EQ(store->GetVocabulary("ada")->ConceptIndex(ComponentType::kObject,
                                                      "is heavy"),
            1);
}

// Jobs that arrive together share the writer's transactions; each still
// gets its own outcome: repeats of one client_request_id stored once, an
// invalid job failing alone, every change its own retrain generation, and
// each user's numbering without gaps.
TEST_P(FeedbackStoreEngineTest, ConcurrentJobsEachGetTheirOwnOutcome) {
  std::unique_ptr<FeedbackStore> store = Open();
  ASSERT_NE(store, nullptr);
  constexpr int kUsers = 4;
  constexpr int kJobsPerUser = 10;
  // Per user, job k: 0-5 new submissions r0..r5, 6-7 repeats of r0 and
  // r1, 8 an unknown condition, 9 a new concept.
  struct Outcome {
    absl::Status status;
    FeedbackStore::WriteResult result;
  };
  std::vector<Outcome> outcomes(kUsers * kJobsPerUser);
  absl::Notification start;
  std::vector<std::thread> threads;
  for (int t = 0; t < kUsers * kJobsPerUser; ++t) {
    threads.emplace_back([&, t] {
      const std::string user = absl::StrCat("user", t % kUsers);
      const int k = t / kUsers;
      FeedbackStore::WriteJob job;
      job.user_id = user;
      if (k < 6) {
        job.submissions.push_back(Submission(user, absl::StrCat("r", k)));
      } else if (k < 8) {
        job.submissions.push_back(Submission(user, absl::StrCat("r", k - 6)));
      } else if (k == 8) {
        job.submissions.push_back(Submission(user, "bad"));
        job.submissions.back().mutable_preferences(0)->add_conditions(
            "user is flying");
      } else {
        v1::ConceptDefinition definition;
        definition.set_component_type(v1::COMPONENT_TYPE_OBJECT);
        definition.set_concept_text("is heavy");
        job.add_concepts.push_back(definition);
      }
      start.WaitForNotification();
      absl::StatusOr<FeedbackStore::WriteResult> result =
          store->Write(std::move(job));
      outcomes[t].status = result.status();
      if (result.ok()) outcomes[t].result = *std::move(result);
    });
  }
  start.Notify();
  for (std::thread& thread : threads) thread.join();

  for (int u = 0; u < kUsers; ++u) {
    const std::string user = absl::StrCat("user", u);
    auto outcome = [&](int k) -> const Outcome& {
      return outcomes[k * kUsers + u];
    };
    std::set<int64_t> generations;
    for (int k = 0; k < kJobsPerUser; ++k) {
      if (k == 8) {
        EXPECT_EQ(outcome(k).status.code(), absl::StatusCode::kInvalidArgument);
        EXPECT_TRUE(absl::StartsWith(outcome(k).status.message(),
                                     "preferences[0].conditions[0]"))
            << outcome(k).status;
        continue;
      }
      ASSERT_TRUE(outcome(k).status.ok())
          << user << " job " << k << ": " << outcome(k).status;
      const int64_t generation = outcome(k).result.retrain_generation;
      if (k == 6 || k == 7) {
        // The original and its repeat: one record, one of them new.
        const FeedbackStore::SubmitResult& repeat =
            outcome(k).result.submissions.at(0);
        const FeedbackStore::SubmitResult& original =
            outcome(k - 6).result.submissions.at(0);
        EXPECT_EQ(repeat.feedback_id, original.feedback_id);
        EXPECT_EQ(repeat.sequence, original.sequence);
        EXPECT_NE(repeat.duplicate, original.duplicate);
      }
      if (k < 8 && outcome(k).result.submissions.at(0).duplicate) {
        EXPECT_EQ(generation, 0);  // nothing changed
        continue;
      }
      EXPECT_GT(generation, 0) << user << " job " << k;
      EXPECT_TRUE(generations.insert(generation).second)
          << user << ": generation " << generation << " given twice";
    }
    // Seven changes (six records, one concept), seven generations.
    EXPECT_EQ(generations.size(), 7u) << user;
    absl::StatusOr<std::vector<v1::Feedback>> records =
        store->List(user, 0, 100);
    ASSERT_TRUE(records.ok()) << records.status();
    std::set<std::string> request_ids;
    for (size_t i = 0; i < records->size(); ++i) {
      EXPECT_EQ((*records)[i].sequence(), static_cast<int64_t>(i + 1));
      request_ids.insert((*records)[i].client_request_id());
    }
    EXPECT_EQ(request_ids,
              (std::set<std::string>{"r0", "r1", "r2", "r3", "r4", "r5"}));
    EXPECT_EQ(store->GetVocabulary(user)->ConceptIndex(ComponentType::kObject,
                                                       "is heavy"),
              1);
  }
  absl::StatusOr<std::vector<FeedbackStore::PendingRetrain>> pending =
      store->PendingRetrains();
  ASSERT_TRUE(pending.ok());
  ASSERT_EQ(pending->size(), static_cast<size_t>(kUsers));
  for (const FeedbackStore::PendingRetrain& retrain : *pending) {
    EXPECT_EQ(retrain.generation, 7) << retrain.user_id;
  }
}

// Two stores on one PostgreSQL database are two replicas: the same
// submissions sent through both at once (a client retrying through another
// replica) are each stored once, and the user's numbering has no repeats.
TEST_F(FeedbackStoreTest, ReplicasOnOnePostgresStoreEachSubmissionOnce) {
  absl::StatusOr<std::string> url = testing::NewDatabaseOnSharedServer();
  ASSERT_TRUE(url.ok()) << url.status();
  spec_ = *url;
  std::unique_ptr<FeedbackStore> first = Open();
  std::unique_ptr<FeedbackStore> second = Open();
  ASSERT_NE(first, nullptr);
  ASSERT_NE(second, nullptr);
  constexpr int kRequests = 40;
  std::atomic<int> duplicates{0};
  std::vector<std::thread> senders;
  for (FeedbackStore* store : {first.get(), second.get()}) {
    for (int t = 0; t < 2; ++t) {
      senders.emplace_back([store, &duplicates] {
        for (int i = 0; i < kRequests; ++i) {
          FeedbackStore::WriteJob job;
          job.user_id = "ada";
          job.submissions.push_back(
              Submission("ada", absl::StrCat("request-", i)));
          absl::StatusOr<FeedbackStore::WriteResult> result =
              store->Write(std::move(job));
          ASSERT_TRUE(result.ok()) << result.status();
          if (result->submissions.at(0).duplicate) ++duplicates;
        }
      });
    }
  }
  for (std::thread& sender : senders) sender.join();
  EXPECT_EQ(duplicates.load(), 3 * kRequests);
  absl::StatusOr<std::vector<v1::Feedback>> all = first->List("ada", 0, 1000);
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->size(), static_cast<size_t>(kRequests));
  std::set<std::string> request_ids;
  std::set<int64_t> sequences;
  for (const v1::Feedback& record : *all) {
    request_ids.insert(record.client_request_id());
    sequences.insert(record.sequence());
  }
  EXPECT_EQ(request_ids.size(), static_cast<size_t>(kRequests));
  EXPECT_EQ(sequences.size(), static_cast<size_t>(kRequests));
  // What one replica wrote, the other reads (nothing cached).
  ASSERT_TRUE(first->Write(ConsentJob("ada", true)).ok());
  EXPECT_TRUE(second->GetPriorConsent("ada")->contribute);
}

// Two replicas' schedulers on one PostgreSQL outbox, each told of the
// changes its own replica wrote and each scanning the whole outbox: every
// user's retrain is sent once, and a claim dies with its replica.
TEST_F(FeedbackStoreTest, ReplicasSendEachRetrainOnceAndADeadOnesClaimsLapse) {
  absl::StatusOr<std::string> url = testing::NewDatabaseOnSharedServer();
  ASSERT_TRUE(url.ok()) << url.status();
  spec_ = *url;
  std::unique_ptr<FeedbackStore> store_a = Open();
  std::unique_ptr<FeedbackStore> store_b = Open();
  ASSERT_NE(store_a, nullptr);
  ASSERT_NE(store_b, nullptr);

  absl::Mutex mutex;
  std::map<std::string, int> sends;
  auto trigger = [&](const std::string& user) {
    absl::SleepFor(absl::Milliseconds(20));  // holds the claim a while
    absl::MutexLock lock(&mutex);
    ++sends[user];
    return absl::OkStatus();
  };
  RetrainSchedulerOptions options;
  options.quiet_period = absl::ZeroDuration();
  options.poll_interval = absl::ZeroDuration();  // dispatched below
  options.concurrency = 4;
  RetrainScheduler scheduler_a(store_a.get(), trigger, options);
  RetrainScheduler scheduler_b(store_b.get(), trigger, options);
  ASSERT_TRUE(scheduler_a.Start().ok());
  ASSERT_TRUE(scheduler_b.Start().ok());
  constexpr int kUsers = 12;
  for (int u = 0; u < kUsers; ++u) {
    const std::string user = absl::StrCat("user-", u);
    for (auto [store, scheduler] : {std::pair{store_a.get(), &scheduler_a},
                                    std::pair{store_b.get(), &scheduler_b}}) {
      FeedbackStore::WriteJob job;
      job.user_id = user;
      job.submissions.push_back(
          Submission(user, absl::StrCat("r", u, "-", store == store_a.get())));
      absl::StatusOr<FeedbackStore::WriteResult> written =
          store->Write(std::move(job));
      ASSERT_TRUE(written.ok()) << written.status();
      scheduler->Notify(user, written->retrain_generation);
    }
  }
  ASSERT_TRUE(scheduler_b.ScanOutbox().ok());  // B also sees A's users
  scheduler_a.DispatchDue();
  scheduler_b.DispatchDue();
  scheduler_a.AwaitNoneInFlight();
  scheduler_b.AwaitNoneInFlight();
  EXPECT_EQ(store_a->CountPendingRetrains().value_or(-1), 0);
  {
    absl::MutexLock lock(&mutex);
    EXPECT_EQ(sends.size(), static_cast<size_t>(kUsers));
    for (const auto& [user, count] : sends) EXPECT_EQ(count, 1) << user;
  }

  // A replica that claimed a retrain and died: its claim goes with it.
  {
    FeedbackStore::WriteJob job;
    job.user_id = "orphan";
    job.submissions.push_back(Submission("orphan", "o1"));
    ASSERT_TRUE(store_a->Write(std::move(job)).ok());
  }
  std::unique_ptr<FeedbackStore> store_c = Open();
  ASSERT_NE(store_c, nullptr);
  absl::StatusOr<FeedbackStore::RetrainClaim> held =
      store_c->ClaimRetrain("orphan");
  ASSERT_TRUE(held.ok() && held->claimed);
  EXPECT_EQ(held->generation, 1);
  absl::StatusOr<FeedbackStore::RetrainClaim> refused =
      store_b->ClaimRetrain("orphan");
  ASSERT_TRUE(refused.ok());
  EXPECT_FALSE(refused->claimed);
  store_c.reset();  // its connection, and with it the claim, is gone
  // The server drops the dead connection's locks on its own time.
  absl::StatusOr<FeedbackStore::RetrainClaim> taken;
  const absl::Time deadline = absl::Now() + absl::Seconds(10);
  do {
    taken = store_b->ClaimRetrain("orphan");
    ASSERT_TRUE(taken.ok()) << taken.status();
    if (!taken->claimed) absl::SleepFor(absl::Milliseconds(20));
  } while (!taken->claimed && absl::Now() < deadline);
  EXPECT_TRUE(taken->claimed);
  EXPECT_EQ(taken->generation, 1);
  ASSERT_TRUE(store_b->ReleaseRetrain("orphan").ok());
}

}  // namespace
}  // namespace taaco
