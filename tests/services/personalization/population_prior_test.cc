// PopulationPrior in process, over a real SQLite ModelStore and sources
// built here from the synthetic user (fragile objects: remind; the rest: do
// now; everything waits while the user sleeps): trained from consenting
// users only, kept when their feedback did not change, found again by a
// new process, guarded against a worse prior, and removed when the last
// consent goes.
#include "services/personalization/population_prior.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"
#include "tests/services/personalization/fake_training_sources.h"

namespace taaco {
namespace {

using ::taaco::testing::SyntheticFeedback;

class PopulationPriorTest : public ::testing::Test {
 protected:
  PopulationPriorTest() : sources_(testing::MakeSyntheticUser().scores) {}

  std::unique_ptr<PopulationPrior> NewPrior() {
    PopulationPrior::Options options;
    // Enough to learn the synthetic user's rule; the guard's trainings
    // make several per Train.
    options.config = testing::OverfitConfig();
    options.config.max_epochs = 40;
    options.check_contributors = 2;
    return std::make_unique<PopulationPrior>(options, &sources_, &sources_,
                                             store_.get(), &install_mutex_);
  }

  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ModelStore>> store =
        ModelStore::Open(directory_.File("models.db"), /*versions_kept=*/5);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
  }

  // What the prior answers for a fragile object while the user is awake.
  static Adaptation FragileWhileAwake(const PopulationPrior& prior) {
    std::shared_ptr<const ServingModel> serving = prior.serving();
    if (serving == nullptr) return Adaptation::kDoNow;
    const testing::SyntheticUser synthetic = testing::MakeSyntheticUser();
    const Task& glass = synthetic.feedback[0].task;  // the wine glass
    std::vector<StateValue> state(
        serving->model->vocabulary().state_variables.size(),
        StateValue::kFalse);
    absl::StatusOr<Prediction> prediction =
        serving->model->Predict(glass, state, synthetic.scores);
    EXPECT_TRUE(prediction.ok()) << prediction.status();
    return prediction.ok() ? prediction->adaptation : Adaptation::kDoNow;
  }

  testing::ScratchDirectory directory_;
  testing::FakeTrainingSources sources_;
  absl::Mutex install_mutex_;
  std::unique_ptr<ModelStore> store_;
};

TEST_F(PopulationPriorTest, NoConsentingUserMeansNoPrior) {
  sources_.SetUser("ann", SyntheticFeedback("ann"), /*consents=*/false);
  std::unique_ptr<PopulationPrior> prior = NewPrior();
  absl::StatusOr<TrainingOutcome> outcome = prior->Train();
  ASSERT_TRUE(outcome.ok()) << outcome.status();
  EXPECT_FALSE(outcome->model_version.has_value());
  EXPECT_EQ(prior->serving(), nullptr);
  EXPECT_EQ(prior->snapshot(), nullptr);
}

TEST_F(PopulationPriorTest, ConsentingUsersTrainItAndUnchangedFeedbackKeepsIt) {
  sources_.SetUser("ann", SyntheticFeedback("ann"), true);
  sources_.SetUser("bea", SyntheticFeedback("bea"), true);
  sources_.SetUser("cid", SyntheticFeedback("cid", /*flipped=*/true), false);
  std::unique_ptr<PopulationPrior> prior = NewPrior();
  absl::StatusOr<TrainingOutcome> first = prior->Train();
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(first->model_version.has_value());
  EXPECT_EQ(first->contributors, 2);  // not cid, who does not consent
  EXPECT_EQ(first->feedback_count, 20);
  EXPECT_TRUE(first->meta.promoted);
  ASSERT_NE(prior->serving(), nullptr);
  EXPECT_NE(prior->snapshot(), nullptr);
  EXPECT_EQ(FragileWhileAwake(*prior), Adaptation::kRemind);

  absl::StatusOr<TrainingOutcome> again = prior->Train();
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->unchanged);
  EXPECT_EQ(again->model_version, first->model_version);

  // A new process over the same store serves the stored prior.
  std::unique_ptr<PopulationPrior> restarted = NewPrior();
  ASSERT_TRUE(restarted->LoadStored().ok());
  ASSERT_NE(restarted->serving(), nullptr);
  EXPECT_EQ(restarted->serving()->meta.version, *first->model_version);
  EXPECT_EQ(FragileWhileAwake(*restarted), Adaptation::kRemind);
}

TEST_F(PopulationPriorTest, AWorsePriorWaitsUnlessAContributorLeaves) {
  for (const char* user : {"ann", "bea"}) {
    sources_.SetUser(user, SyntheticFeedback(user), true);
  }
  std::unique_ptr<PopulationPrior> prior = NewPrior();
  absl::StatusOr<TrainingOutcome> agreed = prior->Train();
  ASSERT_TRUE(agreed.ok()) << agreed.status();
  ASSERT_TRUE(agreed->meta.promoted);
  const int64_t serving_version = *agreed->model_version;

  // A third person who wants the opposite: the pooled prior now answers
  // each contributor left out of it worse, so it is dropped (only the
  // serving prior is ever stored) and the serving one stays.
  sources_.SetUser("dan", SyntheticFeedback("dan", /*flipped=*/true), true);
  absl::StatusOr<TrainingOutcome> worse = prior->Train();
  ASSERT_TRUE(worse.ok()) << worse.status();
  EXPECT_FALSE(worse->unchanged);
  EXPECT_EQ(worse->contributors, 3);
  EXPECT_FALSE(worse->meta.promoted);
  EXPECT_FALSE(worse->meta.rejection_reason.empty());
  EXPECT_EQ(worse->model_version, serving_version);
  EXPECT_EQ(prior->serving()->meta.version, serving_version);
  EXPECT_EQ(FragileWhileAwake(*prior), Adaptation::kRemind);
  absl::StatusOr<std::vector<ModelMeta>> stored =
      store_->Versions(std::string(ModelStore::kPriorOwner));
  ASSERT_TRUE(stored.ok()) << stored.status();
  ASSERT_EQ(stored->size(), 1u);
  EXPECT_EQ(stored->front().version, serving_version);

  // Once ann revokes her consent the serving prior, which holds her
  // feedback, must go, whatever its replacement's figures.
  sources_.SetConsent("ann", false);
  absl::StatusOr<TrainingOutcome> without_ann = prior->Train();
  ASSERT_TRUE(without_ann.ok()) << without_ann.status();
  ASSERT_TRUE(without_ann->model_version.has_value());
  EXPECT_EQ(without_ann->contributors, 2);
  EXPECT_NE(*without_ann->model_version, serving_version);
  EXPECT_EQ(prior->serving()->meta.version, *without_ann->model_version);
}

TEST_F(PopulationPriorTest, TheLastConsentRevokedRemovesEveryVersion) {
  sources_.SetUser("ann", SyntheticFeedback("ann"), true);
  std::unique_ptr<PopulationPrior> prior = NewPrior();
  ASSERT_TRUE(prior->Train().ok());
  ASSERT_NE(prior->serving(), nullptr);
  sources_.SetConsent("ann", false);
  absl::StatusOr<TrainingOutcome> removed = prior->Train();
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_FALSE(removed->model_version.has_value());
  EXPECT_EQ(prior->serving(), nullptr);
  absl::StatusOr<std::vector<ModelMeta>> versions =
      store_->Versions(std::string(ModelStore::kPriorOwner));
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_TRUE(versions->empty());
  // Nor does a new process find one.
  std::unique_ptr<PopulationPrior> restarted = NewPrior();
  ASSERT_TRUE(restarted->LoadStored().ok());
  EXPECT_EQ(restarted->serving(), nullptr);
}

}  // namespace
}  // namespace taaco
