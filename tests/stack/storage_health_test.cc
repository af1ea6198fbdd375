// A service whose storage stops taking writes says so: with feedback-
// ingest's file size limit cut to the size its SQLite files have (as good
// as a full disk: the next commit cannot grow the log), a submission is
// refused as
// UNAVAILABLE, the health entry "taaco.v1.FeedbackIngest.storage" goes
// NOT_SERVING while the service itself stays SERVING, and
// taaco_storage_writable drops to 0; once writes get through again, the
// next submission is stored and both recover.
#include <sys/resource.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/testing/scratch_directory.h"
#include "common/testing/service_process.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;
using grpc::health::v1::HealthCheckResponse;

// Sets the process's soft file size limit; the hard one stays, so that it
// can be raised again without privileges.
void LimitFileSize(pid_t pid, rlim_t bytes) {
  rlimit limit{};
  ASSERT_EQ(prlimit(pid, RLIMIT_FSIZE, nullptr, &limit), 0);
  limit.rlim_cur = bytes;
  ASSERT_EQ(prlimit(pid, RLIMIT_FSIZE, &limit, nullptr), 0);
}

TEST(StorageHealthTest, FailedWritesTakeTheStorageEntryDownUntilOneSucceeds) {
  const int metrics_port = testing::ServiceProcess::ReserveFreePort();
  testing::ScratchDirectory root;
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  options.root = root.path();
  options.feedback_flags = {
      "--retrain_quiet_ms=3600000", "--retrain_max_delay_ms=3600000",
      absl::StrCat("--metrics_listen=127.0.0.1:", metrics_port)};
  absl::StatusOr<std::unique_ptr<TaacoStack>> started =
      TaacoStack::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  const TaacoStack& stack = **started;
  Clients clients(stack);
  testing::GiveSmallVocabulary(*clients.feedback, "disk-user");
  const std::string storage = "taaco.v1.FeedbackIngest.storage";
  EXPECT_EQ(testing::Health(stack, Service::kFeedback, storage),
            HealthCheckResponse::SERVING);
  EXPECT_EQ(
      testing::Value(testing::Scrape(metrics_port),
                     "taaco_storage_writable{service=\"feedback-ingest\"}"),
      1);

  const pid_t pid = stack.pid(Service::kFeedback);
  rlimit before{};
  ASSERT_EQ(prlimit(pid, RLIMIT_FSIZE, nullptr, &before), 0);
  const std::string db =
      TaacoStack::DatabasePath(root.path(), Service::kFeedback);
  uintmax_t largest = 0;
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::error_code error;
    const uintmax_t size = std::filesystem::file_size(db + suffix, error);
    ASSERT_FALSE(error) << db << suffix;
    largest = std::max(largest, size);
  }
  LimitFileSize(pid, static_cast<rlim_t>(largest));
  v1::SubmitFeedbackResponse response;
  const grpc::Status refused = testing::Submit(
      *clients.feedback,
      testing::SmallTask("disk-user", 1, v1::ADAPTATION_DO_NOW), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::UNAVAILABLE)
      << refused.error_message();
  EXPECT_EQ(testing::Health(stack, Service::kFeedback, storage),
            HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(
      testing::Health(stack, Service::kFeedback, "taaco.v1.FeedbackIngest"),
      HealthCheckResponse::SERVING);  // reads still work
  EXPECT_EQ(testing::Health(stack, Service::kFeedback, ""),
            HealthCheckResponse::SERVING);
  EXPECT_EQ(
      testing::Value(testing::Scrape(metrics_port),
                     "taaco_storage_writable{service=\"feedback-ingest\"}"),
      0);
  // Reads are answered meanwhile.
  absl::StatusOr<std::vector<v1::Feedback>> listed =
      testing::ListUserFeedback(*clients.feedback, "disk-user");
  ASSERT_TRUE(listed.ok()) << listed.status();
  EXPECT_EQ(listed->size(), 1u);

  // The disk has room again: the retried submission is stored, and the
  // entry and the metric come back with it.
  LimitFileSize(pid, before.rlim_cur);
  const grpc::Status stored = testing::Submit(
      *clients.feedback,
      testing::SmallTask("disk-user", 1, v1::ADAPTATION_DO_NOW), &response);
  EXPECT_TRUE(stored.ok()) << stored.error_message();
  EXPECT_FALSE(response.duplicate());
  EXPECT_EQ(testing::Health(stack, Service::kFeedback, storage),
            HealthCheckResponse::SERVING);
  EXPECT_EQ(
      testing::Value(testing::Scrape(metrics_port),
                     "taaco_storage_writable{service=\"feedback-ingest\"}"),
      1);
  listed = testing::ListUserFeedback(*clients.feedback, "disk-user");
  ASSERT_TRUE(listed.ok()) << listed.status();
  EXPECT_EQ(listed->size(), 2u);
}

}  // namespace
}  // namespace taaco
