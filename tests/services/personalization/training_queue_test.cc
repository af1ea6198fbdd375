// TrainingQueue on a fake monotonic clock, with no retry thread and no
// sleeps: runs are held at a gate so that the test decides what overlaps.
#include "services/personalization/training_queue.h"

#include <chrono>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "common/util/user_pseudonym.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

using std::chrono::milliseconds;

// A training function whose runs block until released and whose results
// the test chooses.
class ScriptedTraining {
 public:
  absl::StatusOr<TrainingOutcome> Train(const std::string& user_id,
                                        const std::function<bool()>& wanted,
                                        bool settle) {
    absl::MutexLock lock(&mutex_);
    ++started_[user_id];
    if (settle) ++settled_[user_id];
    mutex_.Await(absl::Condition(
        +[](int* releases) { return *releases > 0; }, &releases_));
    --releases_;
    still_wanted_at_end_ = wanted();
    std::vector<absl::Status>& script = results_[user_id];
    if (!script.empty()) {
      absl::Status status = script.front();
      script.erase(script.begin());
      if (!status.ok()) return status;
    }
    TrainingOutcome outcome;
    outcome.model_version = ++version_;
    // As UserModelTraining: warm when it can continue, never when settling.
    outcome.warm_started = !settle && warm_.contains(user_id);
    return outcome;
  }

  // The user's runs continue warm from now on (unless settling).
  void TrainWarm(const std::string& user_id) {
    absl::MutexLock lock(&mutex_);
    warm_.insert(user_id);
  }
  int settled(const std::string& user_id) {
    absl::MutexLock lock(&mutex_);
    return settled_[user_id];
  }

  // Lets `n` runs finish.
  void Release(int n = 1) {
    absl::MutexLock lock(&mutex_);
    releases_ += n;
  }
  // The user's next runs' results, in order (OK after these).
  void Script(const std::string& user_id, std::vector<absl::Status> results) {
    absl::MutexLock lock(&mutex_);
    results_[user_id] = std::move(results);
  }
  void AwaitStarted(const std::string& user_id, int runs) {
    absl::MutexLock lock(&mutex_);
    auto reached = [&] { return started_[user_id] >= runs; };
    mutex_.Await(absl::Condition(&reached));
  }
  int started(const std::string& user_id) {
    absl::MutexLock lock(&mutex_);
    return started_[user_id];
  }
  bool still_wanted_at_end() {
    absl::MutexLock lock(&mutex_);
    return still_wanted_at_end_;
  }

 private:
  absl::Mutex mutex_;
  std::map<std::string, int> started_ ABSL_GUARDED_BY(mutex_);
  std::map<std::string, int> settled_ ABSL_GUARDED_BY(mutex_);
  std::set<std::string> warm_ ABSL_GUARDED_BY(mutex_);
  int releases_ ABSL_GUARDED_BY(mutex_) = 0;
  int64_t version_ ABSL_GUARDED_BY(mutex_) = 0;
  bool still_wanted_at_end_ ABSL_GUARDED_BY(mutex_) = false;
  std::map<std::string, std::vector<absl::Status>> results_
      ABSL_GUARDED_BY(mutex_);
};

class TrainingQueueTest : public ::testing::Test {
 protected:
  TrainingQueue::Options Options() {
    TrainingQueue::Options options;
    options.threads = 1;
    options.initial_retry = absl::Milliseconds(500);
    options.max_retry = absl::Seconds(2);
    options.max_failure_retry = absl::Seconds(8);
    options.retry_poll_interval = absl::ZeroDuration();
    options.clock = &clock_;
    options.settle_after = absl::Seconds(60);
    return options;
  }
  std::unique_ptr<TrainingQueue> MakeQueue() {
    return std::make_unique<TrainingQueue>(
        [this](const std::string& user, const std::function<bool()>& wanted,
               bool settle) { return training_.Train(user, wanted, settle); },
        Options());
  }

  // Returns once every run started so far has finished and been recorded:
  // with one thread, another user's run starts only after them.
  static void Drain(TrainingQueue& queue) {
    ASSERT_TRUE(queue.Schedule("drain")->Wait().ok());
  }

  FakeMonotonicClock clock_;
  ScriptedTraining training_;
};

TEST_F(TrainingQueueTest, RequestsWhileQueuedJoinOneRun) {
  auto queue = MakeQueue();
  // u1 occupies the only thread; u2's three requests queue behind it.
  auto first = queue->Schedule("u1");
  training_.AwaitStarted("u1", 1);
  auto a = queue->Schedule("u2");
  auto b = queue->Schedule("u2");
  auto c = queue->Schedule("u2");
  EXPECT_TRUE(queue->InProgress("u2"));
  training_.Release(2);
  ASSERT_TRUE(first->Wait().ok());
  const auto result = a->Wait();
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(b->Wait()->model_version, result->model_version);
  EXPECT_EQ(c->Wait()->model_version, result->model_version);
  EXPECT_EQ(training_.started("u2"), 1);
  EXPECT_FALSE(queue->InProgress("u2"));
}

TEST_F(TrainingQueueTest, ARequestDuringARunCausesExactlyOneMoreRun) {
  auto queue = MakeQueue();
  auto before = queue->Schedule("u1");
  training_.AwaitStarted("u1", 1);
  // Both arrive while the first run reads older feedback.
  auto during1 = queue->Schedule("u1");
  auto during2 = queue->Schedule("u1");
  training_.Release(2);
  const auto first = before->Wait();
  const auto second = during1->Wait();
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_GT(*second->model_version, *first->model_version);
  EXPECT_EQ(during2->Wait()->model_version, second->model_version);
  EXPECT_EQ(training_.started("u1"), 2);
}

TEST_F(TrainingQueueTest, AFailedRunIsRetriedAfterItsBackoffWhichDoubles) {
  auto queue = MakeQueue();
  training_.Script("u1", {absl::InternalError("bad feedback"),
                          absl::InternalError("bad feedback")});
  training_.Release(100);
  EXPECT_EQ(queue->Schedule("u1")->Wait().status().code(),
            absl::StatusCode::kInternal);
  ASSERT_TRUE(queue->LastFailure("u1").has_value());
  EXPECT_EQ(queue->LastFailure("u1")->attempts, 1);
  EXPECT_EQ(queue->LastFailure("u1")->error, "bad feedback");

  clock_.Advance(milliseconds(499));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  clock_.Advance(milliseconds(1));
  queue->StartDueRetries();
  training_.AwaitStarted("u1", 2);
  Drain(*queue);
  EXPECT_EQ(queue->LastFailure("u1")->attempts, 2);

  // The second failure doubled the wait to 1 s; the third run succeeds.
  clock_.Advance(milliseconds(999));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  clock_.Advance(milliseconds(1));
  queue->StartDueRetries();
  training_.AwaitStarted("u1", 3);
  Drain(*queue);
  EXPECT_FALSE(queue->LastFailure("u1").has_value());
  clock_.Advance(std::chrono::hours(1));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  EXPECT_EQ(training_.started("u1"), 3);
}

TEST_F(TrainingQueueTest, SuccessClearsTheFailureAndStopsRetrying) {
  auto queue = MakeQueue();
  training_.Script("u1", {absl::UnavailableError("feedback-ingest down")});
  training_.Release(100);
  EXPECT_EQ(queue->Schedule("u1")->Wait().status().code(),
            absl::StatusCode::kUnavailable);
  EXPECT_TRUE(queue->LastFailure("u1").has_value());
  EXPECT_TRUE(queue->Schedule("u1")->Wait().ok());
  EXPECT_FALSE(queue->LastFailure("u1").has_value());
  clock_.Advance(std::chrono::hours(1));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  EXPECT_EQ(training_.started("u1"), 2);
}

TEST_F(TrainingQueueTest, AWarmRunIsSettledOnceTheUserIsQuiet) {
  auto queue = MakeQueue();
  training_.Release(100);
  ASSERT_TRUE(queue->Schedule("u1")->Wait().ok());  // in full: nothing due
  training_.TrainWarm("u1");
  ASSERT_TRUE(queue->Schedule("u1")->Wait().ok());  // warm
  clock_.Advance(std::chrono::seconds(59));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));

  // New feedback before the minute is up: warm again, and the minute
  // starts over from its run.
  ASSERT_TRUE(queue->Schedule("u1")->Wait().ok());
  clock_.Advance(std::chrono::seconds(59));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  EXPECT_EQ(training_.settled("u1"), 0);
  clock_.Advance(std::chrono::seconds(1));
  queue->StartDueRetries();
  training_.AwaitStarted("u1", 4);
  Drain(*queue);
  EXPECT_EQ(training_.settled("u1"), 1);

  // Settled in full: nothing more to do, however long the user is quiet.
  clock_.Advance(std::chrono::hours(5));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  EXPECT_EQ(training_.started("u1"), 4);
}

TEST_F(TrainingQueueTest, SettlingWaitsForAnIdleQueueAndTakesOneAtATime) {
  auto queue = MakeQueue();
  training_.TrainWarm("u1");
  training_.TrainWarm("u2");
  training_.Release(2);
  ASSERT_TRUE(queue->Schedule("u1")->Wait().ok());
  ASSERT_TRUE(queue->Schedule("u2")->Wait().ok());
  clock_.Advance(std::chrono::minutes(2));

  // u3's new feedback is running: both settlings wait.
  auto busy = queue->Schedule("u3");
  training_.AwaitStarted("u3", 1);
  queue->StartDueRetries();
  EXPECT_EQ(training_.settled("u1") + training_.settled("u2"), 0);
  training_.Release(1);
  ASSERT_TRUE(busy->Wait().ok());

  // Idle now: one settling run, then the other.
  queue->StartDueRetries();
  EXPECT_EQ(static_cast<int>(queue->InProgress("u1")) +
                static_cast<int>(queue->InProgress("u2")),
            1);
  queue->StartDueRetries();  // the first is still queued or running
  training_.Release(2);      // it, then the drain
  Drain(*queue);
  EXPECT_EQ(training_.settled("u1") + training_.settled("u2"), 1);
  queue->StartDueRetries();
  training_.Release(2);
  Drain(*queue);
  EXPECT_EQ(training_.settled("u1"), 1);
  EXPECT_EQ(training_.settled("u2"), 1);
}

TEST_F(TrainingQueueTest, AFailureLogsTheUserOnlyByPseudonym) {
  auto queue = MakeQueue();
  const std::string user = "grandma-rosa";
  training_.Script(user, {absl::UnavailableError(absl::StrCat(
                             "user ", user, " is being trained elsewhere"))});
  training_.Release(100);
  ::testing::internal::CaptureStderr();
  const absl::Status failed = queue->Schedule(user)->Wait().status();
  const std::string logged = ::testing::internal::GetCapturedStderr();
  // The caller is told as it was; the log keeps the message, not the id.
  EXPECT_NE(failed.message().find(user), absl::string_view::npos);
  EXPECT_EQ(logged.find(user), std::string::npos) << logged;
  EXPECT_NE(logged.find(absl::StrCat("user ", LoggedUserId(user),
                                     " is being trained elsewhere")),
            std::string::npos)
      << logged;
}

TEST_F(TrainingQueueTest, UnavailableRetriesAreCappedAtTheirMaximum) {
  auto queue = MakeQueue();
  training_.Script("u1",
                   std::vector<absl::Status>(
                       5, absl::UnavailableError("concept-scoring down")));
  training_.Release(100);
  EXPECT_FALSE(queue->Schedule("u1")->Wait().ok());
  // Backoffs 0.5, 1, 2, then 2 s again: max_retry caps the doubling.
  const std::vector<milliseconds> waits = {
      milliseconds(500), milliseconds(1000), milliseconds(2000),
      milliseconds(2000)};
  for (size_t i = 0; i < waits.size(); ++i) {
    SCOPED_TRACE(i);
    clock_.Advance(waits[i] - milliseconds(1));
    queue->StartDueRetries();
    ASSERT_FALSE(queue->InProgress("u1"));
    clock_.Advance(milliseconds(1));
    queue->StartDueRetries();
    training_.AwaitStarted("u1", static_cast<int>(i) + 2);
    Drain(*queue);
  }
  EXPECT_EQ(queue->LastFailure("u1")->attempts, 5);
}

TEST_F(TrainingQueueTest, ADeletionDuringARunMakesItUnwantedAndDropsItsRetry) {
  auto queue = MakeQueue();
  training_.Script("u1", {absl::InternalError("failed after the deletion")});
  auto run = queue->Schedule("u1");
  training_.AwaitStarted("u1", 1);
  queue->NoteDeletion("u1");
  training_.Release(1);
  EXPECT_FALSE(run->Wait().ok());
  EXPECT_FALSE(training_.still_wanted_at_end());
  EXPECT_FALSE(queue->LastFailure("u1").has_value());
  clock_.Advance(std::chrono::hours(1));
  queue->StartDueRetries();
  EXPECT_FALSE(queue->InProgress("u1"));
  EXPECT_EQ(training_.started("u1"), 1);
}

}  // namespace
}  // namespace taaco
