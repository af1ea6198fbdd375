// The audit log on each engine: entries read back newest first, paged,
// filtered by time and by user; users appear only as pseudonyms (the same
// for every entry of one user, never the id); services sharing one
// database list only their own; retention expires the oldest, a bounded
// number per pass.
#include "common/audit/audit_log.h"

#include <set>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/storage/both_engines.h"

namespace taaco {
namespace {

SqlMigrations AuditSchema() {
  return {.name = "audit_log_test",
          .sqlite = {AuditLog::Schema(SqlDialect::kSqlite)},
          .postgres = {AuditLog::Schema(SqlDialect::kPostgres)}};
}

class AuditLogTest : public ::testing::TestWithParam<SqlDialect> {
 protected:
  void SetUp() override {
    absl::StatusOr<std::string> spec =
        testing::StoreSpecFor(GetParam(), directory_.File("service.db"));
    ASSERT_TRUE(spec.ok()) << spec.status();
    spec_ = *spec;
  }
  std::unique_ptr<AuditLog> Open(AuditLog::Options options) {
    absl::StatusOr<std::unique_ptr<SqlDatabase>> db =
        OpenSqlDatabase(spec_, AuditSchema());
    EXPECT_TRUE(db.ok()) << db.status();
    if (!db.ok()) return nullptr;
    absl::StatusOr<std::unique_ptr<AuditLog>> log =
        AuditLog::Open(*std::move(db), std::move(options));
    EXPECT_TRUE(log.ok()) << log.status();
    return log.ok() ? *std::move(log) : nullptr;
  }
  static AuditEntry Entry(const AuditLog& log, const std::string& method,
                          const std::string& user, int64_t unix_ms) {
    AuditEntry entry;
    entry.time_unix_ms = unix_ms;
    entry.method = method;
    entry.caller_subject = "ops-alice";
    entry.caller_role = "operator";
    entry.user_ref = log.UserRef(user);
    entry.outcome = "OK";
    return entry;
  }

  testing::ScratchDirectory directory_;
  std::string spec_;
};

TEST_P(AuditLogTest, ListsNewestFirstByTimeAndUserUnderPseudonyms) {
  std::unique_ptr<AuditLog> log = Open({.service = "feedback-ingest"});
  ASSERT_NE(log, nullptr);
  const int64_t t0 = absl::ToUnixMillis(absl::Now()) - 60'000;
  for (int i = 0; i < 30; ++i) {
    log->Record(Entry(*log, i % 3 == 0 ? "/x/DeleteUser" : "/x/SubmitFeedback",
                      i % 2 == 0 ? "alice-77" : "bob-88", t0 + i));
  }
  log->Flush();

  std::vector<AuditEntry> all;
  std::string token;
  do {
    absl::StatusOr<AuditLog::Page> page = log->List({}, "", 7, token);
    ASSERT_TRUE(page.ok()) << page.status();
    all.insert(all.end(), page->entries.begin(), page->entries.end());
    token = page->next_page_token;
  } while (!token.empty());
  ASSERT_EQ(all.size(), 30u);
  std::set<std::string> refs;
  for (size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(all[i].time_unix_ms, t0 + 29 - static_cast<int64_t>(i));
    EXPECT_TRUE(absl::StartsWith(all[i].user_ref, "u_")) << all[i].user_ref;
    EXPECT_FALSE(absl::StrContains(all[i].user_ref, "alice"));
    refs.insert(all[i].user_ref);
  }
  EXPECT_EQ(refs.size(), 2u);  // one pseudonym per user

  absl::StatusOr<AuditLog::Page> alice = log->List({}, "alice-77", 100, "");
  ASSERT_TRUE(alice.ok());
  EXPECT_EQ(alice->entries.size(), 15u);
  for (const AuditEntry& entry : alice->entries) {
    EXPECT_EQ(entry.user_ref, log->UserRef("alice-77"));
    EXPECT_EQ(entry.caller_subject, "ops-alice");
  }
  absl::StatusOr<AuditLog::Page> window =
      log->List({t0 + 10, t0 + 20}, "", 100, "");
  ASSERT_TRUE(window.ok());
  EXPECT_EQ(window->entries.size(), 10u);

  // A reopened log (a restart, another replica) keeps the pseudonyms.
  const std::string alice_ref = log->UserRef("alice-77");
  log.reset();
  std::unique_ptr<AuditLog> reopened = Open({.service = "feedback-ingest"});
  ASSERT_NE(reopened, nullptr);
  EXPECT_EQ(reopened->UserRef("alice-77"), alice_ref);
}

TEST_P(AuditLogTest, ServicesSharingADatabaseListOnlyTheirOwn) {
  std::unique_ptr<AuditLog> feedback = Open({.service = "feedback-ingest"});
  std::unique_ptr<AuditLog> scoring = Open({.service = "concept-scoring"});
  ASSERT_NE(feedback, nullptr);
  ASSERT_NE(scoring, nullptr);
  const int64_t now = absl::ToUnixMillis(absl::Now());
  feedback->Record(Entry(*feedback, "/f/DeleteUser", "carol", now));
  scoring->Record(Entry(*scoring, "/s/ImportScores", "", now));
  feedback->Flush();
  scoring->Flush();
  absl::StatusOr<AuditLog::Page> page = scoring->List({}, "", 100, "");
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->entries.size(), 1u);
  EXPECT_EQ(page->entries[0].method, "/s/ImportScores");
  EXPECT_EQ(page->entries[0].user_ref, "");
}

TEST_P(AuditLogTest, RetentionExpiresTheOldestBoundedPerPass) {
  std::unique_ptr<AuditLog> log = Open({.service = "personalization",
                                        .retention = absl::Hours(1),
                                        .expiry_interval = absl::Hours(24),
                                        .expiry_batch = 5});
  ASSERT_NE(log, nullptr);
  const int64_t now = absl::ToUnixMillis(absl::Now());
  for (int i = 0; i < 12; ++i) {
    log->Record(Entry(*log, "/p/Train", "dave", now - 2 * 3600'000 + i));
  }
  log->Record(Entry(*log, "/p/Train", "dave", now));
  log->Flush();
  std::vector<int> passes;
  for (int pass = 0; pass < 4; ++pass) {
    absl::StatusOr<int> expired = log->ExpireOnce();
    ASSERT_TRUE(expired.ok()) << expired.status();
    passes.push_back(*expired);
  }
  EXPECT_EQ(passes, (std::vector<int>{5, 5, 2, 0}));
  absl::StatusOr<AuditLog::Page> left = log->List({}, "", 100, "");
  ASSERT_TRUE(left.ok());
  ASSERT_EQ(left->entries.size(), 1u);
  EXPECT_EQ(left->entries[0].time_unix_ms, now);
}

TAACO_INSTANTIATE_ON_BOTH_ENGINES(AuditLogTest);

}  // namespace
}  // namespace taaco
