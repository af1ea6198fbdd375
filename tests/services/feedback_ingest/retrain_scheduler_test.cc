// RetrainScheduler on a fake monotonic clock (no sleeps) over a real
// FeedbackStore: debouncing, the latest-by bound, backoff after failures,
// and an outbox cleared only as far as a successful retrain covered.
#include "services/feedback_ingest/retrain_scheduler.h"

#include <deque>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

using std::chrono::milliseconds;

// Records every trigger and answers from a script; each call can be
// waited for, and held until released.
class ScriptedTrigger {
 public:
  absl::Status operator()(const std::string& user) {
    absl::MutexLock lock(&mutex_);
    calls_.push_back(user);
    mutex_.Await(absl::Condition(
        +[](ScriptedTrigger* t)
             ABSL_EXCLUSIVE_LOCKS_REQUIRED(t->mutex_) { return !t->hold_; },
        this));
    absl::Status status = absl::OkStatus();
    if (!answers_.empty()) {
      status = answers_.front();
      answers_.pop_front();
    }
    return status;
  }
  void Answer(absl::Status status) {
    absl::MutexLock lock(&mutex_);
    answers_.push_back(std::move(status));
  }
  void Hold(bool hold) {
    absl::MutexLock lock(&mutex_);
    hold_ = hold;
  }
  // Waits until `count` calls have started.
  void AwaitCalls(size_t count) {
    absl::MutexLock lock(&mutex_);
    auto started = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_) {
      return calls_.size() >= count;
    };
    mutex_.Await(absl::Condition(&started));
  }
  size_t calls() {
    absl::MutexLock lock(&mutex_);
    return calls_.size();
  }

 private:
  absl::Mutex mutex_;
  std::vector<std::string> calls_ ABSL_GUARDED_BY(mutex_);
  std::deque<absl::Status> answers_ ABSL_GUARDED_BY(mutex_);
  bool hold_ ABSL_GUARDED_BY(mutex_) = false;
};

class RetrainSchedulerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ =
        std::filesystem::temp_directory_path() /
        absl::StrCat(
            "retrain_scheduler_test_", getpid(), "_",
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(directory_);
    store_ = *FeedbackStore::Open((directory_ / "feedback.db").string(),
                                  Vocabulary());
    RetrainSchedulerOptions options;
    options.poll_interval = absl::ZeroDuration();  // the test dispatches
    options.clock = &clock_;
    scheduler_ = std::make_unique<RetrainScheduler>(
        store_.get(),
        [this](const std::string& user) { return trigger_(user); }, options);
    ASSERT_TRUE(scheduler_->Start().ok());
  }
  void TearDown() override {
    scheduler_.reset();
    store_.reset();
    std::filesystem::remove_all(directory_);
  }

  // Waits for the `count`th call and for the scheduler to take its answer.
  void AwaitSent(size_t count) {
    trigger_.AwaitCalls(count);
    scheduler_->AwaitNoneInFlight();
  }

  // A change of the user's vocabulary, as the store records it.
  int64_t Change(const std::string& user) {
    FeedbackStore::WriteJob job;
    job.user_id = user;
    v1::ConceptDefinition& definition = job.add_concepts.emplace_back();
    definition.set_component_type(v1::COMPONENT_TYPE_OBJECT);
    definition.set_concept_text(absl::StrCat("concept ", ++changes_));
    const int64_t generation =
        store_->Write(std::move(job))->retrain_generation;
    scheduler_->Notify(user, generation);
    return generation;
  }
  size_t Outbox() { return store_->PendingRetrains()->size(); }

  std::filesystem::path directory_;
  FakeMonotonicClock clock_;
  ScriptedTrigger trigger_;
  std::unique_ptr<FeedbackStore> store_;
  std::unique_ptr<RetrainScheduler> scheduler_;
  int changes_ = 0;
};

TEST_F(RetrainSchedulerTest, SendsOnceTheFeedbackPausedAndClearsTheOutbox) {
  Change("u1");
  clock_.Advance(milliseconds(200));
  Change("u1");
  clock_.Advance(milliseconds(200));
  scheduler_->DispatchDue();  // 200 ms since the last change: not yet
  EXPECT_EQ(trigger_.calls(), 0u);
  clock_.Advance(milliseconds(100));
  scheduler_->DispatchDue();
  AwaitSent(1);
  EXPECT_EQ(scheduler_->pending(), 0u);
  EXPECT_EQ(Outbox(), 0u);
}

TEST_F(RetrainSchedulerTest, SendsAtTheLatestAfterTheMaximumDelay) {
  for (int i = 0; i < 14; ++i) {  // a change every 250 ms, for 3.5 s
    Change("busy");
    clock_.Advance(milliseconds(250));
    scheduler_->DispatchDue();
  }
  AwaitSent(1);
  EXPECT_EQ(trigger_.calls(), 1u);
}

TEST_F(RetrainSchedulerTest, AFailedRetrainStaysInTheOutboxAndBacksOff) {
  trigger_.Answer(absl::UnavailableError("personalization is down"));
  trigger_.Answer(absl::InternalError("training failed"));
  Change("u2");
  clock_.Advance(milliseconds(300));
  scheduler_->DispatchDue();
  AwaitSent(1);
  EXPECT_EQ(Outbox(), 1u);
  EXPECT_EQ(scheduler_->pending(), 1u);
  scheduler_->DispatchDue();  // backing off 500 ms
  clock_.Advance(milliseconds(499));
  scheduler_->DispatchDue();
  EXPECT_EQ(trigger_.calls(), 1u);
  clock_.Advance(milliseconds(1));
  scheduler_->DispatchDue();
  AwaitSent(2);
  EXPECT_EQ(Outbox(), 1u);
  clock_.Advance(milliseconds(999));  // the backoff doubled
  scheduler_->DispatchDue();
  EXPECT_EQ(trigger_.calls(), 2u);
  clock_.Advance(milliseconds(1));
  scheduler_->DispatchDue();
  AwaitSent(3);
  EXPECT_EQ(Outbox(), 0u);
  EXPECT_EQ(scheduler_->pending(), 0u);
}

// A change made while a retrain is in flight is not covered by it: the
// outbox keeps it, and the next retrain is sent for it.
TEST_F(RetrainSchedulerTest, AChangeDuringARetrainIsSentAgain) {
  Change("u3");
  clock_.Advance(milliseconds(300));
  trigger_.Hold(true);
  scheduler_->DispatchDue();
  trigger_.AwaitCalls(1);
  Change("u3");
  scheduler_->DispatchDue();  // in flight: not sent twice at once
  trigger_.Hold(false);
  AwaitSent(1);
  EXPECT_EQ(Outbox(), 1u);
  clock_.Advance(milliseconds(300));
  scheduler_->DispatchDue();
  AwaitSent(2);
  EXPECT_EQ(Outbox(), 0u);
}

// The outbox of a previous run is sent at once after a restart.
TEST_F(RetrainSchedulerTest, ARestartSendsWhatTheOutboxHolds) {
  trigger_.Answer(absl::UnavailableError("down"));
  Change("u4");
  clock_.Advance(milliseconds(300));
  scheduler_->DispatchDue();
  AwaitSent(1);
  scheduler_.reset();
  RetrainSchedulerOptions options;
  options.poll_interval = absl::ZeroDuration();
  options.clock = &clock_;
  scheduler_ = std::make_unique<RetrainScheduler>(
      store_.get(), [this](const std::string& user) { return trigger_(user); },
      options);
  ASSERT_TRUE(scheduler_->Start().ok());
  scheduler_->DispatchDue();
  AwaitSent(2);
  EXPECT_EQ(Outbox(), 0u);
}

}  // namespace
}  // namespace taaco
