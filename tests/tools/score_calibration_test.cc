#include "tools/eval/score_calibration.h"

#include <cmath>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace taaco {
namespace {

constexpr char kSharp[] = "can cut someone";

TaskFeedback TaskWithObject(const std::string& object, bool names_it) {
  TaskFeedback feedback;
  feedback.task.action = "using the " + object;
  feedback.task.activity = "cooking";
  feedback.task.objects = {object};
  feedback.task.locations = {"kitchen"};
  PreferenceLevel level;
  if (names_it) {
    level.explanations.push_back({ComponentType::kObject, object, kSharp});
  }
  feedback.levels.push_back(level);
  return feedback;
}

class ScoreCalibrationTest : public ::testing::Test {
 protected:
  double Similarity(const std::string& a, const std::string& b) const {
    const std::vector<float> x = embedder_.EmbedOne(a);
    const std::vector<float> y = embedder_.EmbedOne(b);
    double dot = 0;
    for (size_t i = 0; i < x.size(); ++i) dot += double{x[i]} * y[i];
    return dot;
  }
  // `items` (objects) scoring `score` for the concept.
  static ConceptScoreTable Base(const std::vector<std::string>& items,
                                double score) {
    ConceptScoreTable table;
    for (const std::string& item : items) {
      table.Set(ComponentType::kObject, item, kSharp, score);
    }
    return table;
  }
  double Score(const ConceptScoreTable& table, const std::string& item) const {
    return table.Find(ComponentType::kObject, item, kSharp).value_or(-1);
  }

  HashedNgramEmbedder embedder_;
};

TEST_F(ScoreCalibrationTest, EachSimilarComponentMovesOnceTowardTheNamedOne) {
  const ConceptScoreTable base =
      Base({"kitchen knife", "bread knife", "teddy bear"}, 0.4);
  const double near = Similarity("kitchen knife", "bread knife");
  const double far = Similarity("kitchen knife", "teddy bear");
  ASSERT_GT(near, far + 0.1);
  const double threshold = (near + far) / 2;

  // "kitchen knife" named in three tasks, "bread knife" in two test tasks.
  const std::vector<TaskFeedback> training = {
      TaskWithObject("kitchen knife", true),
      TaskWithObject("Kitchen Knife", true),
      TaskWithObject("kitchen knife", true)};
  const std::vector<TaskFeedback> test = {TaskWithObject("bread knife", false),
                                          TaskWithObject("bread knife", false),
                                          TaskWithObject("teddy bear", false)};
  const ConceptScoreTable calibrated =
      CalibrateScores(base, training, test, threshold, embedder_);
  EXPECT_DOUBLE_EQ(Score(calibrated, "kitchen knife"), 1.0);
  EXPECT_NEAR(Score(calibrated, "bread knife"), 0.4 + near * 0.6, 1e-12);
  EXPECT_DOUBLE_EQ(Score(calibrated, "teddy bear"), 0.4);

  // Named once, the same result: repetition does not compound.
  const ConceptScoreTable once =
      CalibrateScores(base, {TaskWithObject("kitchen knife", true)}, test,
                      threshold, embedder_);
  EXPECT_DOUBLE_EQ(Score(once, "bread knife"),
                   Score(calibrated, "bread knife"));
}

TEST_F(ScoreCalibrationTest, SeveralSimilarNamedItemsPullByTheClosestOne) {
  const ConceptScoreTable base =
      Base({"kitchen knife", "butter knife", "bread knife"}, 0.2);
  const double kitchen = Similarity("kitchen knife", "bread knife");
  const double butter = Similarity("butter knife", "bread knife");
  // Far enough apart that the closest one is told from the other.
  ASSERT_GT(std::abs(kitchen - butter), 0.01);
  const std::vector<TaskFeedback> training = {
      TaskWithObject("kitchen knife", true),
      TaskWithObject("butter knife", true)};
  const ConceptScoreTable calibrated =
      CalibrateScores(base, training, {TaskWithObject("bread knife", false)},
                      std::min(kitchen, butter) - 0.01, embedder_);
  EXPECT_NEAR(Score(calibrated, "bread knife"),
              0.2 + std::max(kitchen, butter) * 0.8, 1e-12);
}

TEST_F(ScoreCalibrationTest, PairsTheBaseLacksStayMissing) {
  const ConceptScoreTable base = Base({"kitchen knife"}, 0.4);
  const ConceptScoreTable calibrated =
      CalibrateScores(base, {TaskWithObject("kitchen knife", true)},
                      {TaskWithObject("bread knife", false)}, 0.0, embedder_);
  EXPECT_FALSE(calibrated.Find(ComponentType::kObject, "bread knife", kSharp)
                   .has_value());
}

}  // namespace
}  // namespace taaco
