// The decision journal on each engine: decisions read back as recorded,
// newest first, paged without repeats and within a time window; another
// user's decision is NOT_FOUND like a missing one; a deleted user's
// decisions (queued ones too) are gone, on SQLite overwritten in the file
// and its log; retention and the per-user cap expire the oldest, a bounded
// number per pass; and a stuck database drops decisions instead of growing
// the queue.
#include "services/personalization/decision_journal.h"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/testing/scratch_directory.h"
#include "google/protobuf/util/time_util.h"
#include "gtest/gtest.h"
#include "services/personalization/model_store.h"
#include "tests/storage/both_engines.h"

namespace taaco {
namespace {

using google::protobuf::util::TimeUtil;

v1::Decision MakeDecision(const std::string& user, const std::string& id,
                          int64_t unix_ms, const std::string& action) {
  v1::Decision decision;
  decision.set_decision_id(id);
  decision.set_user_id(user);
  *decision.mutable_decided_at() = TimeUtil::MillisecondsToTimestamp(unix_ms);
  decision.set_caller_subject("robot-7");
  decision.mutable_task()->set_action(action);
  decision.mutable_task()->set_activity("tidying up");
  decision.mutable_task()->add_objects("knife");
  decision.mutable_task()->add_locations("kitchen");
  v1::StateVariable* asleep = decision.mutable_state()->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(true);
  v1::PredictResponse* answer = decision.mutable_answer();
  answer->set_adaptation(v1::ADAPTATION_DO_NOW);
  answer->set_model_version(3);
  answer->set_decision_id(id);
  v1::Explanation* why = answer->add_explanations();
  why->set_state_variable("user is asleep");
  why->set_probability(0.4);
  why->set_sentence("the user is asleep");
  return decision;
}

// What Predict queues for `decision` (its answer without the id).
DecisionJournal::Entry EntryOf(const v1::Decision& decision) {
  const int64_t unix_ms =
      TimeUtil::TimestampToMilliseconds(decision.decided_at());
  v1::PredictResponse answer = decision.answer();
  answer.clear_decision_id();
  return {decision.decision_id(), decision.user_id(), unix_ms,
          DecisionJournal::SerializeRecord(unix_ms, decision.caller_subject(),
                                           decision.task(), decision.state(),
                                           answer)};
}

class DecisionJournalTest : public ::testing::TestWithParam<SqlDialect> {
 protected:
  void SetUp() override {
    absl::StatusOr<std::string> spec = testing::StoreSpecFor(
        GetParam(), directory_.File("personalization.db"));
    ASSERT_TRUE(spec.ok()) << spec.status();
    spec_ = *spec;
  }
  std::unique_ptr<DecisionJournal> Open(DecisionJournal::Options options = {}) {
    absl::StatusOr<std::unique_ptr<SqlDatabase>> db =
        OpenSqlDatabase(spec_, ModelStore::Schema());
    EXPECT_TRUE(db.ok()) << db.status();
    if (!db.ok()) return nullptr;
    return std::make_unique<DecisionJournal>(*std::move(db), options);
  }
  static void Record(DecisionJournal& journal, const v1::Decision& decision) {
    DecisionJournal::Entry entry = EntryOf(decision);
    ASSERT_TRUE(journal.Record(entry));
  }

  testing::ScratchDirectory directory_;
  std::string spec_;
};

TEST_P(DecisionJournalTest, ListsNewestFirstInPagesAndWithinAWindow) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const int64_t t0 = 1'800'000'000'000;
  for (int i = 0; i < 25; ++i) {
    // Two decisions share each millisecond: the id breaks the tie.
    Record(*journal, MakeDecision("u1", absl::StrCat("dec_", 100 + i),
                                  t0 + i / 2, absl::StrCat("task ", i)));
  }
  Record(*journal, MakeDecision("u2", "dec_other", t0, "someone else's"));
  journal->Flush();

  std::vector<std::string> seen;
  std::string token;
  int pages = 0;
  do {
    absl::StatusOr<DecisionJournal::Page> page =
        journal->List("u1", {}, 10, token);
    ASSERT_TRUE(page.ok()) << page.status();
    for (const v1::Decision& decision : page->decisions) {
      seen.push_back(decision.decision_id());
      EXPECT_EQ(decision.user_id(), "u1");
    }
    token = page->next_page_token;
    ++pages;
  } while (!token.empty());
  EXPECT_EQ(pages, 3);
  ASSERT_EQ(seen.size(), 25u);
  for (int i = 0; i < 25; ++i) {
    EXPECT_EQ(seen[i], absl::StrCat("dec_", 124 - i));  // newest first
  }

  // What was recorded is what is read.
  absl::StatusOr<v1::Decision> got = journal->Get("u1", "dec_107");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(
      got->SerializeAsString(),
      MakeDecision("u1", "dec_107", t0 + 3, "task 7").SerializeAsString());

  // [t0 + 2, t0 + 4): decisions 4 to 7.
  absl::StatusOr<DecisionJournal::Page> window =
      journal->List("u1", {t0 + 2, t0 + 4}, 100, "");
  ASSERT_TRUE(window.ok());
  ASSERT_EQ(window->decisions.size(), 4u);
  EXPECT_EQ(window->decisions.front().decision_id(), "dec_107");
  EXPECT_EQ(window->decisions.back().decision_id(), "dec_104");
  EXPECT_TRUE(window->next_page_token.empty());

  EXPECT_EQ(journal->List("u1", {}, 10, "garbage").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// What Predict queues (the answer serialized field by field, without
// copying it into a Decision) reads back as the Decision it stands for.
TEST_P(DecisionJournalTest, ARecordSerializedWhereAnsweredReadsBackWhole) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const v1::Decision expected =
      MakeDecision("u1", "dec_0190000000001234567890abcdef", 1'800'000'000'123,
                   "wiping the counter");
  DecisionJournal::Entry entry = EntryOf(expected);
  ASSERT_TRUE(journal->Record(entry));
  journal->Flush();
  absl::StatusOr<v1::Decision> got = journal->Get("u1", expected.decision_id());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->SerializeAsString(), expected.SerializeAsString())
      << got->ShortDebugString();
}

TEST_P(DecisionJournalTest, AnotherUsersDecisionIsNotFoundLikeAMissingOne) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  Record(*journal, MakeDecision("u2", "dec_theirs", 1'800'000'000'000, "x"));
  journal->Flush();
  const absl::Status foreign = journal->Get("u1", "dec_theirs").status();
  const absl::Status missing = journal->Get("u1", "dec_nothing").status();
  EXPECT_EQ(foreign.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(foreign, missing);  // the same words: nothing to tell apart
  EXPECT_TRUE(journal->Get("u2", "dec_theirs").ok());
}

std::string ReadFiles(const std::string& db) {
  std::string all;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::ifstream file(db + suffix, std::ios::binary);
    std::stringstream bytes;
    bytes << file.rdbuf();
    all += bytes.str();
  }
  return all;
}

TEST_P(DecisionJournalTest, DeletingAUserRemovesQueuedAndStoredDecisions) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const int64_t now = absl::ToUnixMillis(absl::Now());
  for (int i = 0; i < 50; ++i) {
    Record(*journal, MakeDecision("gone-qx81", absl::StrCat("dec_g", i), now,
                                  "polishing the qx81 silver teapot"));
  }
  Record(*journal, MakeDecision("stays", "dec_s", now, "watering plants"));
  journal->Flush();
  // Some still queued when the deletion comes.
  for (int i = 50; i < 60; ++i) {
    Record(*journal, MakeDecision("gone-qx81", absl::StrCat("dec_g", i), now,
                                  "polishing the qx81 silver teapot"));
  }
  absl::StatusOr<int> deleted = journal->DeleteUser("gone-qx81");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 60);
  absl::StatusOr<DecisionJournal::Page> left =
      journal->List("gone-qx81", {}, 100, "");
  ASSERT_TRUE(left.ok());
  EXPECT_TRUE(left->decisions.empty());
  EXPECT_TRUE(journal->Get("stays", "dec_s").ok());
  if (GetParam() == SqlDialect::kSqlite) {
    const std::string bytes = ReadFiles(directory_.File("personalization.db"));
    EXPECT_EQ(bytes.find("gone-qx81"), std::string::npos);
    EXPECT_EQ(bytes.find("qx81 silver teapot"), std::string::npos);
    EXPECT_NE(bytes.find("watering plants"), std::string::npos);
  }
}

TEST_P(DecisionJournalTest, RetentionAndThePerUserCapExpireTheOldest) {
  DecisionJournal::Options options;
  options.retention = absl::Hours(1);
  options.per_user_cap = 5;
  options.expiry_batch = 4;
  options.expiry_interval = absl::Hours(24);  // passes run by the test
  std::unique_ptr<DecisionJournal> journal = Open(options);
  ASSERT_NE(journal, nullptr);
  const int64_t now = absl::ToUnixMillis(absl::Now());
  for (int i = 0; i < 3; ++i) {  // expired
    Record(*journal, MakeDecision("old", absl::StrCat("dec_o", i),
                                  now - 2 * 3600 * 1000 + i, "old"));
  }
  for (int i = 0; i < 8; ++i) {  // 3 over the cap
    Record(*journal,
           MakeDecision("busy", absl::StrCat("dec_b", i), now + i, "busy"));
  }
  journal->Flush();
  int total = 0;
  for (int pass = 0; pass < 4; ++pass) {
    absl::StatusOr<int> expired = journal->ExpireOnce();
    ASSERT_TRUE(expired.ok()) << expired.status();
    EXPECT_LE(*expired, options.expiry_batch);  // bounded per pass
    total += *expired;
  }
  EXPECT_EQ(total, 6);
  absl::StatusOr<DecisionJournal::Page> old = journal->List("old", {}, 10, "");
  ASSERT_TRUE(old.ok());
  EXPECT_TRUE(old->decisions.empty());
  absl::StatusOr<DecisionJournal::Page> busy =
      journal->List("busy", {}, 10, "");
  ASSERT_TRUE(busy.ok());
  ASSERT_EQ(busy->decisions.size(), 5u);
  EXPECT_EQ(busy->decisions.front().decision_id(), "dec_b7");
  EXPECT_EQ(busy->decisions.back().decision_id(), "dec_b3");
}

TEST_P(DecisionJournalTest, AStuckDatabaseDropsDecisionsInsteadOfQueueing) {
  DecisionJournal::Options options;
  options.queue_capacity = 16;
  std::unique_ptr<DecisionJournal> journal = Open(options);
  ASSERT_NE(journal, nullptr);
  // Another connection holds the write lock: the writer waits on it.
  absl::StatusOr<std::unique_ptr<SqlDatabase>> blocker =
      OpenSqlDatabase(spec_, ModelStore::Schema());
  ASSERT_TRUE(blocker.ok());
  ASSERT_TRUE((*blocker)->Begin().ok());
  if (GetParam() == SqlDialect::kPostgres) {
    ASSERT_TRUE((*blocker)->Execute("LOCK TABLE decisions").ok());
  }
  int accepted = 0;
  const int64_t now = absl::ToUnixMillis(absl::Now());
  for (int i = 0; i < 2000; ++i) {
    v1::Decision decision =
        MakeDecision("flood", absl::StrCat("dec_f", i), now, "flood");
    DecisionJournal::Entry entry = EntryOf(decision);
    if (journal->Record(entry)) ++accepted;
  }
  EXPECT_LE(journal->queued(), options.queue_capacity);
  // The queue and at most one batch in the writer's hands.
  EXPECT_LE(accepted, static_cast<int>(options.queue_capacity) + 512);
  EXPECT_GE(accepted, static_cast<int>(options.queue_capacity));
  (*blocker)->Rollback();
  journal->Flush();
  absl::StatusOr<DecisionJournal::Page> stored =
      journal->List("flood", {}, 1000, "");
  ASSERT_TRUE(stored.ok());
  EXPECT_LE(static_cast<int>(stored->decisions.size()), accepted);
}

TAACO_INSTANTIATE_ON_BOTH_ENGINES(DecisionJournalTest);

}  // namespace
}  // namespace taaco
