// UserModelTraining in process, over a real SQLite ModelStore, a real
// ModelRegistry and sources built here from the synthetic user: the first
// training starts over (from the population prior when there is one), new
// feedback continues warm, deleted feedback or a correction starts over,
// repeated feedback keeps the serving model, no feedback removes every
// version, and a model deleted meanwhile is never stored.
#include "services/personalization/user_model_training.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "services/personalization/population_prior.h"
#include "tests/core/synthetic_user.h"
#include "tests/services/personalization/fake_training_sources.h"

namespace taaco {
namespace {

using ::taaco::testing::SyntheticFeedback;

constexpr char kUser[] = "grandpa";

class UserModelTrainingTest : public ::testing::Test {
 protected:
  UserModelTrainingTest() : sources_(testing::MakeSyntheticUser().scores) {}

  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ModelStore>> store =
        ModelStore::Open(directory_.File("models.db"), /*versions_kept=*/5);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    registry_ = std::make_unique<ModelRegistry>(store_.get(), /*capacity=*/8);
  }

  std::unique_ptr<UserModelTraining> NewTraining(
      const PopulationPrior* prior = nullptr) {
    UserModelTraining::Options options;
    // The tests look at how trainings start, not at what they learn.
    options.config = testing::OverfitConfig();
    options.config.max_epochs = 30;
    options.warm_retrain_epochs = 10;
    options.full_retrain_every = 20;
    return std::make_unique<UserModelTraining>(options, &sources_, &sources_,
                                               store_.get(), registry_.get(),
                                               prior, &install_mutex_);
  }

  // The synthetic user's first `count` tasks.
  static UserFeedback FirstTasks(int count) {
    UserFeedback feedback = SyntheticFeedback(kUser);
    feedback.tasks.resize(count);
    feedback.feedback_ids.resize(count);
    feedback.corrects_decision.resize(count);
    return feedback;
  }

  TrainingOutcome Train(UserModelTraining& training, bool settle = false) {
    absl::StatusOr<TrainingOutcome> outcome = training.Train(
        kUser, [] { return true; }, settle);
    EXPECT_TRUE(outcome.ok()) << outcome.status();
    return outcome.ok() ? *std::move(outcome) : TrainingOutcome{};
  }

  int64_t ServingVersion() {
    absl::StatusOr<std::shared_ptr<const ServingModel>> serving =
        registry_->Get(kUser);
    return serving.ok() ? (*serving)->meta.version : -1;
  }

  testing::ScratchDirectory directory_;
  testing::FakeTrainingSources sources_;
  absl::Mutex install_mutex_;
  std::unique_ptr<ModelStore> store_;
  std::unique_ptr<ModelRegistry> registry_;
};

TEST_F(UserModelTrainingTest, NewFeedbackContinuesWarmAndRepeatsKeepTheModel) {
  std::unique_ptr<UserModelTraining> training = NewTraining();
  sources_.SetUser(kUser, FirstTasks(8), false);
  const TrainingOutcome first = Train(*training);
  ASSERT_TRUE(first.model_version.has_value());
  EXPECT_FALSE(first.warm_started);
  EXPECT_FALSE(first.from_prior);  // there is none
  EXPECT_EQ(first.feedback_count, 8);
  EXPECT_TRUE(first.meta.promoted);
  EXPECT_EQ(ServingVersion(), *first.model_version);

  sources_.SetUser(kUser, FirstTasks(9), false);
  const TrainingOutcome warm = Train(*training);
  ASSERT_TRUE(warm.model_version.has_value());
  EXPECT_TRUE(warm.warm_started);
  EXPECT_EQ(warm.feedback_count, 9);
  EXPECT_GT(*warm.model_version, *first.model_version);
  if (warm.meta.promoted) {
    EXPECT_EQ(ServingVersion(), *warm.model_version);
  }

  // The same feedback again: nothing is trained, the serving model stands.
  const int64_t serving = ServingVersion();
  const TrainingOutcome repeated = Train(*training);
  EXPECT_TRUE(repeated.unchanged);
  EXPECT_EQ(ServingVersion(), serving);
  absl::StatusOr<std::vector<ModelMeta>> versions = store_->Versions(kUser);
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_EQ(versions->size(), 2u);
}

TEST_F(UserModelTrainingTest, SettlingTrainsAWarmModelInFullOnce) {
  std::unique_ptr<UserModelTraining> training = NewTraining();
  sources_.SetUser(kUser, FirstTasks(8), false);
  ASSERT_TRUE(Train(*training).model_version.has_value());
  sources_.SetUser(kUser, FirstTasks(9), false);
  const TrainingOutcome warm = Train(*training);
  ASSERT_TRUE(warm.warm_started);
  // A repeated request where no warm state is kept (another replica)
  // trains nothing: the warm version came from this very feedback.
  std::unique_ptr<UserModelTraining> other_replica = NewTraining();
  EXPECT_TRUE(Train(*other_replica).unchanged);

  // The same feedback, settled: trained anew in full.
  const TrainingOutcome settled = Train(*training, /*settle=*/true);
  ASSERT_TRUE(settled.model_version.has_value());
  EXPECT_FALSE(settled.unchanged);
  EXPECT_FALSE(settled.warm_started);
  EXPECT_EQ(settled.feedback_count, 9);
  EXPECT_GT(*settled.model_version, *warm.model_version);

  // Once trained in full, neither settling again nor a repeated request
  // trains anything.
  const int64_t serving = ServingVersion();
  EXPECT_TRUE(Train(*training, /*settle=*/true).unchanged);
  EXPECT_TRUE(Train(*training).unchanged);
  EXPECT_EQ(ServingVersion(), serving);
  absl::StatusOr<std::vector<ModelMeta>> versions = store_->Versions(kUser);
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_EQ(versions->size(), 3u);
}

TEST_F(UserModelTrainingTest, DeletedFeedbackAndCorrectionsStartOver) {
  std::unique_ptr<UserModelTraining> training = NewTraining();
  sources_.SetUser(kUser, FirstTasks(8), false);
  ASSERT_TRUE(Train(*training).model_version.has_value());

  // One task deleted: nothing of it may linger in continued weights.
  UserFeedback fewer = FirstTasks(8);
  fewer.tasks.erase(fewer.tasks.begin() + 2);
  fewer.feedback_ids.erase(fewer.feedback_ids.begin() + 2);
  fewer.corrects_decision.erase(fewer.corrects_decision.begin() + 2);
  sources_.SetUser(kUser, fewer, false);
  const TrainingOutcome after_deletion = Train(*training);
  ASSERT_TRUE(after_deletion.model_version.has_value());
  EXPECT_FALSE(after_deletion.warm_started);
  EXPECT_EQ(after_deletion.feedback_count, 7);

  // A correction of a recorded decision is trained in full too.
  UserFeedback corrected = fewer;
  const UserFeedback all = SyntheticFeedback(kUser);
  corrected.tasks.push_back(all.tasks[9]);
  corrected.feedback_ids.push_back(all.feedback_ids[9]);
  corrected.corrects_decision.push_back(true);
  sources_.SetUser(kUser, corrected, false);
  const TrainingOutcome after_correction = Train(*training);
  ASSERT_TRUE(after_correction.model_version.has_value());
  EXPECT_FALSE(after_correction.warm_started);

  // An ordinary addition after that continues warm again.
  corrected.tasks.push_back(all.tasks[8]);
  corrected.feedback_ids.push_back(all.feedback_ids[8]);
  corrected.corrects_decision.push_back(false);
  sources_.SetUser(kUser, corrected, false);
  EXPECT_TRUE(Train(*training).warm_started);
}

TEST_F(UserModelTrainingTest, AFirstTrainingStartsFromThePrior) {
  sources_.SetUser("contributor", SyntheticFeedback("contributor"), true);
  PopulationPrior::Options prior_options;
  prior_options.config = testing::OverfitConfig();
  prior_options.config.max_epochs = 30;
  PopulationPrior prior(prior_options, &sources_, &sources_, store_.get(),
                        &install_mutex_);
  ASSERT_TRUE(prior.Train().ok());
  ASSERT_NE(prior.snapshot(), nullptr);

  std::unique_ptr<UserModelTraining> training = NewTraining(&prior);
  sources_.SetUser(kUser, FirstTasks(4), false);
  const TrainingOutcome first = Train(*training);
  ASSERT_TRUE(first.model_version.has_value());
  EXPECT_TRUE(first.from_prior);
  EXPECT_FALSE(first.warm_started);
}

TEST_F(UserModelTrainingTest, NoFeedbackLeftRemovesEveryVersion) {
  std::unique_ptr<UserModelTraining> training = NewTraining();
  sources_.SetUser(kUser, FirstTasks(6), false);
  ASSERT_TRUE(Train(*training).model_version.has_value());
  sources_.SetUser(kUser, UserFeedback{}, false);
  const TrainingOutcome removed = Train(*training);
  EXPECT_FALSE(removed.model_version.has_value());
  EXPECT_EQ(ServingVersion(), -1);
  absl::StatusOr<std::vector<ModelMeta>> versions = store_->Versions(kUser);
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_TRUE(versions->empty());
}

TEST_F(UserModelTrainingTest, AModelDeletedMeanwhileIsNeverStored) {
  std::unique_ptr<UserModelTraining> training = NewTraining();
  sources_.SetUser(kUser, FirstTasks(6), false);
  absl::StatusOr<TrainingOutcome> outcome =
      training->Train(kUser, [] { return false; });
  EXPECT_TRUE(absl::IsAborted(outcome.status())) << outcome.status();
  EXPECT_EQ(ServingVersion(), -1);
  absl::StatusOr<std::vector<ModelMeta>> versions = store_->Versions(kUser);
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_TRUE(versions->empty());
}

}  // namespace
}  // namespace taaco
