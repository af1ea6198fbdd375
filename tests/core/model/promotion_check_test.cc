// PromotionCheck on a small user built here: the replay judges both models
// by the person's latest preferences; a new prohibited error or a drop in
// replay accuracy beyond the tolerance keeps a candidate out.
#include "common/core/model/promotion_check.h"

#include <memory>
#include <vector>

#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

using ::taaco::testing::OverfitConfig;

// The synthetic user, except that fragile objects are to be left alone
// instead of reminded about.
std::vector<TaskFeedback> LeaveFragileAlone(std::vector<TaskFeedback> tasks) {
  for (TaskFeedback& task : tasks) {
    PreferenceLevel& otherwise = task.levels.back();
    if (otherwise.adaptation == Adaptation::kRemind) {
      otherwise.adaptation = Adaptation::kNoAction;
    }
  }
  return tasks;
}

class PromotionCheckTest : public ::testing::Test {
 protected:
  void SetUp() override { user_ = testing::MakeSyntheticUser(); }

  std::unique_ptr<const ServedModel> TrainedOn(
      const std::vector<TaskFeedback>& tasks, const ModelConfig& config) {
    auto points = ExpandForTraining(tasks, user_.vocabulary);
    EXPECT_TRUE(points.ok()) << points.status();
    auto trainer = ModelTrainer::Create(config, user_.vocabulary, embedder_);
    EXPECT_TRUE(trainer.ok()) << trainer.status();
    EXPECT_TRUE((*trainer)->Train(*points, user_.scores).ok());
    auto served = ServedModel::FromSnapshot((*trainer)->snapshot(), &embedder_);
    EXPECT_TRUE(served.ok()) << served.status();
    return *std::move(served);
  }

  std::vector<Datapoint> Replay(const std::vector<TaskFeedback>& tasks) {
    auto points = PromotionCheck::ReplayPoints(tasks, user_.vocabulary);
    EXPECT_TRUE(points.ok()) << points.status();
    return *std::move(points);
  }

  testing::SyntheticUser user_;
  HashedNgramEmbedder embedder_;
};

TEST_F(PromotionCheckTest, ReplayKeepsEachTasksLatestFeedbackInCompleteStates) {
  std::vector<TaskFeedback> tasks = user_.feedback;
  const std::vector<TaskFeedback> changed = LeaveFragileAlone(user_.feedback);
  tasks.push_back(changed[0]);  // the wine glass: remind -> leave alone
  const std::vector<Datapoint> replay = Replay(tasks);
  // As many points as the feedback without the repeat expands into.
  auto once = ExpandForTraining(user_.feedback, user_.vocabulary);
  ASSERT_TRUE(once.ok());
  EXPECT_EQ(replay.size(), once->size());
  int wine_glass_points = 0;
  for (const Datapoint& point : replay) {
    for (StateValue value : point.state) EXPECT_NE(value, StateValue::kUnknown);
    if (point.task.objects[0] != "wine glass") continue;
    ++wine_glass_points;
    EXPECT_NE(point.label, Adaptation::kRemind) << "the older feedback";
  }
  EXPECT_GT(wine_glass_points, 0);
  // Drawn from a fixed seed: the same every time.
  const std::vector<Datapoint> again = Replay(tasks);
  ASSERT_EQ(again.size(), replay.size());
  for (size_t i = 0; i < replay.size(); ++i) {
    EXPECT_EQ(again[i].state, replay[i].state);
  }
}

TEST_F(PromotionCheckTest,
       ANewProhibitedErrorKeepsACandidateOutAndAChangeOfMindDoesNot) {
  const std::vector<TaskFeedback> leave_alone =
      LeaveFragileAlone(user_.feedback);
  // Learnt that fragile objects are reminded about / left alone.
  std::unique_ptr<const ServedModel> reminds =
      TrainedOn(user_.feedback, OverfitConfig());
  std::unique_ptr<const ServedModel> leaves =
      TrainedOn(leave_alone, OverfitConfig());
  // The person says to leave fragile objects alone; a candidate that
  // reminds instead makes no prohibited error (reminding is not acting),
  // but one that learnt to act would.
  const std::vector<Datapoint> replay = Replay(leave_alone);
  auto same =
      PromotionCheck::Decide(*leaves, leaves.get(), replay, user_.scores, 0.02);
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_TRUE(same->promote);
  EXPECT_EQ(same->new_prohibited, 0);
  EXPECT_EQ(same->candidate.correct, same->baseline.correct);

  // A person who now wants reminders where they said leave alone: their
  // new feedback is what the replay expects, so the model that learnt it
  // is promoted over the one that leaves things alone.
  std::vector<TaskFeedback> changed_mind = leave_alone;
  for (const TaskFeedback& task : user_.feedback) changed_mind.push_back(task);
  const std::vector<Datapoint> after = Replay(changed_mind);
  auto change =
      PromotionCheck::Decide(*reminds, leaves.get(), after, user_.scores, 0.02);
  ASSERT_TRUE(change.ok()) << change.status();
  EXPECT_TRUE(change->promote) << change->reason;
  EXPECT_GT(change->candidate.accuracy(), change->baseline.accuracy());

  // Judged by the older preferences instead, the same model is worse.
  auto by_old = PromotionCheck::Decide(*reminds, leaves.get(), replay,
                                       user_.scores, 0.02);
  ASSERT_TRUE(by_old.ok());
  EXPECT_FALSE(by_old->promote);
  EXPECT_NE(by_old->reason.find("replay accuracy"), std::string::npos)
      << by_old->reason;

  // Do-now for the fragile objects where the person said leave alone: new
  // prohibited errors, rejected whatever the tolerance.
  std::vector<TaskFeedback> act_on_fragile = leave_alone;
  for (TaskFeedback& task : act_on_fragile) {
    if (task.levels.back().adaptation == Adaptation::kNoAction) {
      task.levels.back().adaptation = Adaptation::kDoNow;
    }
  }
  std::unique_ptr<const ServedModel> acts =
      TrainedOn(act_on_fragile, OverfitConfig());
  auto prohibited =
      PromotionCheck::Decide(*acts, leaves.get(), replay, user_.scores, 1.0);
  ASSERT_TRUE(prohibited.ok());
  EXPECT_FALSE(prohibited->promote);
  EXPECT_GT(prohibited->new_prohibited, 0);
  EXPECT_LE(prohibited->new_prohibited, prohibited->candidate.prohibited);
  EXPECT_NE(prohibited->reason.find("leave the task alone"), std::string::npos)
      << prohibited->reason;

  // Nothing to compare with: promoted, with its own figures.
  auto first =
      PromotionCheck::Decide(*acts, nullptr, replay, user_.scores, 0.02);
  ASSERT_TRUE(first.ok());
  EXPECT_TRUE(first->promote);
  EXPECT_EQ(first->candidate.points, static_cast<int>(replay.size()));
  EXPECT_EQ(first->baseline.points, 0);
}

}  // namespace
}  // namespace taaco
