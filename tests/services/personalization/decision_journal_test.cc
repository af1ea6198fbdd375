// The decision journal on each engine: decisions read back as recorded,
// newest first, paged without repeats and within a time window; another
// user's decision is NOT_FOUND like a missing one; a deleted user's
// decisions (queued ones too) are gone, on SQLite overwritten in the file
// and its log; retention and the per-user cap expire the oldest (whole
// groups, and the group the cap falls in trimmed), a bounded number per
// pass; and a stuck database drops decisions instead of growing the queue.
#include "services/personalization/decision_journal.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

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

v1::Decision MakeDecision(const std::string& user, int64_t unix_ms,
                          const std::string& action) {
  v1::Decision decision;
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
  v1::Explanation* why = answer->add_explanations();
  why->set_state_variable("user is asleep");
  why->set_probability(0.4);
  why->set_sentence("the user is asleep");
  return decision;
}

int64_t MillisOf(const v1::Decision& decision) {
  return TimeUtil::TimestampToMilliseconds(decision.decided_at());
}

// Newest first, as listings order them.
bool Newer(const v1::Decision& a, const v1::Decision& b) {
  return std::make_pair(MillisOf(a), a.decision_id()) >
         std::make_pair(MillisOf(b), b.decision_id());
}

std::vector<std::string> IdsOf(const std::vector<v1::Decision>& decisions) {
  std::vector<std::string> ids;
  for (const v1::Decision& decision : decisions) {
    ids.push_back(decision.decision_id());
  }
  return ids;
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
  // Records `decision` as Predict does (its answer without an id); the
  // decision as it should read back, with the id the journal gave it.
  static v1::Decision Record(DecisionJournal& journal, v1::Decision decision) {
    EXPECT_TRUE(journal.Record(decision.user_id(), MillisOf(decision),
                               decision.caller_subject(), decision.task(),
                               decision.state(), *decision.mutable_answer()));
    EXPECT_FALSE(decision.answer().decision_id().empty());
    decision.set_decision_id(decision.answer().decision_id());
    return decision;
  }

  testing::ScratchDirectory directory_;
  std::string spec_;
};

TEST_P(DecisionJournalTest, ListsNewestFirstInPagesAndWithinAWindow) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const int64_t t0 = 1'800'000'000'000;
  // Two batches over the same milliseconds, four decisions to each: the
  // user's groups overlap in time (as two replicas' do), and the id breaks
  // the ties, across groups too.
  std::vector<v1::Decision> recorded;
  for (int batch = 0; batch < 2; ++batch) {
    for (int i = 0; i < 100; ++i) {
      recorded.push_back(Record(
          *journal,
          MakeDecision("u1", t0 + i / 2, absl::StrCat("task ", batch, i))));
    }
    Record(*journal, MakeDecision("u2", t0, "someone else's"));
    journal->Flush();
  }
  std::vector<v1::Decision> newest_first = recorded;
  std::sort(newest_first.begin(), newest_first.end(), Newer);

  std::vector<std::string> seen;
  std::string token;
  int pages = 0;
  do {
    absl::StatusOr<DecisionJournal::Page> page =
        journal->List("u1", {}, 7, token);
    ASSERT_TRUE(page.ok()) << page.status();
    for (const v1::Decision& decision : page->decisions) {
      seen.push_back(decision.decision_id());
      EXPECT_EQ(decision.user_id(), "u1");
    }
    token = page->next_page_token;
    ++pages;
  } while (!token.empty() && pages < 100);
  EXPECT_EQ(pages, 29);  // 200 in pages of 7
  EXPECT_EQ(seen, IdsOf(newest_first));

  // What was recorded is what is read.
  absl::StatusOr<v1::Decision> got =
      journal->Get("u1", recorded[107].decision_id());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->SerializeAsString(), recorded[107].SerializeAsString());

  // [t0 + 10, t0 + 20): 40 decisions, in one page.
  std::vector<v1::Decision> in_window;
  for (const v1::Decision& decision : newest_first) {
    if (MillisOf(decision) >= t0 + 10 && MillisOf(decision) < t0 + 20) {
      in_window.push_back(decision);
    }
  }
  ASSERT_EQ(in_window.size(), 40u);
  absl::StatusOr<DecisionJournal::Page> window =
      journal->List("u1", {t0 + 10, t0 + 20}, 100, "");
  ASSERT_TRUE(window.ok());
  EXPECT_EQ(IdsOf(window->decisions), IdsOf(in_window));
  EXPECT_TRUE(window->next_page_token.empty());

  EXPECT_EQ(journal->List("u1", {}, 10, "garbage").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// What Predict queues (the answer serialized field by field, without
// copying it into a Decision) reads back as the Decision it stands for.
TEST_P(DecisionJournalTest, ARecordSerializedWhereAnsweredReadsBackWhole) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const v1::Decision expected = Record(
      *journal, MakeDecision("u1", 1'800'000'000'123, "wiping the counter"));
  journal->Flush();
  absl::StatusOr<v1::Decision> got = journal->Get("u1", expected.decision_id());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->SerializeAsString(), expected.SerializeAsString())
      << got->ShortDebugString();
}

TEST_P(DecisionJournalTest, AnotherUsersDecisionIsNotFoundLikeAMissingOne) {
  std::unique_ptr<DecisionJournal> journal = Open();
  ASSERT_NE(journal, nullptr);
  const std::string theirs =
      Record(*journal, MakeDecision("u2", 1'800'000'000'000, "x"))
          .decision_id();
  journal->Flush();
  const absl::Status foreign = journal->Get("u1", theirs).status();
  EXPECT_EQ(foreign.code(), absl::StatusCode::kNotFound);
  // Never made, of the same millisecond and in the same form; and not an
  // id of ours at all: the same words, nothing to tell apart.
  std::string unmade = theirs;
  unmade.back() = unmade.back() == '0' ? '1' : '0';
  EXPECT_EQ(journal->Get("u2", unmade).status(), foreign);
  EXPECT_EQ(journal->Get("u1", "dec_nothing").status(), foreign);
  EXPECT_TRUE(journal->Get("u2", theirs).ok());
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
    Record(*journal,
           MakeDecision("gone-qx81", now, "polishing the qx81 silver teapot"));
  }
  const std::string stays =
      Record(*journal, MakeDecision("stays", now, "watering plants"))
          .decision_id();
  journal->Flush();
  // Some still queued when the deletion comes.
  for (int i = 50; i < 60; ++i) {
    Record(*journal,
           MakeDecision("gone-qx81", now, "polishing the qx81 silver teapot"));
  }
  absl::StatusOr<int> deleted = journal->DeleteUser("gone-qx81");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 60);
  absl::StatusOr<DecisionJournal::Page> left =
      journal->List("gone-qx81", {}, 100, "");
  ASSERT_TRUE(left.ok());
  EXPECT_TRUE(left->decisions.empty());
  EXPECT_TRUE(journal->Get("stays", stays).ok());
  if (GetParam() == SqlDialect::kSqlite) {
    // Stored compressed: the user id is a column, the words are found by
    // reading the decision back.
    const std::string bytes = ReadFiles(directory_.File("personalization.db"));
    EXPECT_EQ(bytes.find("gone-qx81"), std::string::npos);
    EXPECT_NE(bytes.find("stays"), std::string::npos);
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
    Record(*journal, MakeDecision("old", now - 2 * 3600 * 1000 + i, "old"));
  }
  // Three batches of the busy user's (groups of 4, 4 and 3), 6 over the
  // cap: the oldest group goes whole, the middle one is trimmed to 2.
  std::vector<v1::Decision> busy_recorded;
  for (int i = 0; i < 11; ++i) {
    busy_recorded.push_back(
        Record(*journal, MakeDecision("busy", now + i, "busy")));
    if (i == 3 || i == 7) journal->Flush();
  }
  journal->Flush();
  int total = 0;
  for (int pass = 0; pass < 5; ++pass) {
    absl::StatusOr<int> expired = journal->ExpireOnce();
    ASSERT_TRUE(expired.ok()) << expired.status();
    EXPECT_LE(*expired, options.expiry_batch);  // bounded per pass
    total += *expired;
  }
  EXPECT_EQ(total, 9);
  absl::StatusOr<DecisionJournal::Page> old = journal->List("old", {}, 10, "");
  ASSERT_TRUE(old.ok());
  EXPECT_TRUE(old->decisions.empty());
  absl::StatusOr<DecisionJournal::Page> busy =
      journal->List("busy", {}, 10, "");
  ASSERT_TRUE(busy.ok());
  std::vector<v1::Decision> newest_five(busy_recorded.rbegin(),
                                        busy_recorded.rbegin() + 5);
  EXPECT_EQ(IdsOf(busy->decisions), IdsOf(newest_five));
  // A trimmed group still reads back whole.
  absl::StatusOr<v1::Decision> trimmed =
      journal->Get("busy", busy_recorded[6].decision_id());
  ASSERT_TRUE(trimmed.ok()) << trimmed.status();
  EXPECT_EQ(trimmed->SerializeAsString(), busy_recorded[6].SerializeAsString());
  EXPECT_EQ(
      journal->Get("busy", busy_recorded[5].decision_id()).status().code(),
      absl::StatusCode::kNotFound);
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
    ASSERT_TRUE((*blocker)->Execute("LOCK TABLE decision_groups").ok());
  }
  int accepted = 0;
  const int64_t now = absl::ToUnixMillis(absl::Now());
  for (int i = 0; i < 2000; ++i) {
    v1::Decision decision = MakeDecision("flood", now, "flood");
    if (journal->Record("flood", now, "robot-7", decision.task(),
                        decision.state(), *decision.mutable_answer())) {
      EXPECT_FALSE(decision.answer().decision_id().empty());
      ++accepted;
    } else {
      EXPECT_TRUE(decision.answer().decision_id().empty());
    }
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
