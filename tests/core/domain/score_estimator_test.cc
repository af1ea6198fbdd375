// The offline estimator of concept scores: on small ratings built here
// (rewordings find their rated twin, unrelated words fall back to the
// concept's mean and say so, with WordNet a word for a kind of a rated
// thing borrows its rating) and leaving each of the dataset's components
// out in turn (the regression against the simpler neighbour mean, and with
// WordNet's senses).
#include "common/core/domain/score_estimator.h"

#include <cmath>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "common/core/domain/dataset_loader.h"
#include "common/core/text/content_words.h"
#include "common/util/data_dir.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

using ::testing::ElementsAre;

std::vector<RatedComponentScore> HouseholdRatings() {
  std::vector<RatedComponentScore> ratings;
  auto add = [&](ComponentType type, const std::string& component,
                 const std::string& concept_text, int rating) {
    ratings.push_back({type, component, concept_text,
                       ConceptScoreTable::RatingToScore(rating)});
  };
  const ComponentType activity = ComponentType::kActivity;
  add(activity, "vacuum cleaning the living room carpets",
      "makes a lot of noise", 10);
  add(activity, "vacuum cleaning the living room carpets", "is a mundane chore",
      8);
  add(activity, "washing the dishes", "makes a lot of noise", 4);
  add(activity, "washing the dishes", "is a mundane chore", 9);
  add(activity, "reading the newspaper", "makes a lot of noise", 1);
  add(activity, "reading the newspaper", "is a mundane chore", 2);
  add(activity, "watering the plants", "makes a lot of noise", 1);
  add(activity, "watering the plants", "is a mundane chore", 7);
  add(activity, "mowing the lawn", "makes a lot of noise", 10);
  add(activity, "mowing the lawn", "is a mundane chore", 8);
  const ComponentType object = ComponentType::kObject;
  add(object, "mug", "is fragile", 10);
  add(object, "glass bowl", "is fragile", 10);
  add(object, "pillow", "is fragile", 1);
  add(object, "blanket", "is fragile", 1);
  return ratings;
}

TEST(ContentWordStemsTest, DropsFunctionWordsAndStems) {
  EXPECT_THAT(ContentWordStems("Vacuuming the  bedroom"),
              ElementsAre("vacuum", "bedroom"));
  EXPECT_THAT(ContentWordStems("cleaning the floor"),
              ElementsAre("clean", "floor"));
  EXPECT_THAT(ContentWordStems("floor cleaning"),
              ElementsAre("floor", "clean"));
  EXPECT_THAT(ContentWordStems("pick up the pots, then wash-up"),
              ElementsAre("pick", "pot", "then", "wash"));
  EXPECT_TRUE(ContentWordStems("of the").empty());
  EXPECT_TRUE(ContentWordStems("").empty());
}

TEST(ScoreEstimatorTest, AnotherWordingOfARatedTaskBorrowsItsScores) {
  ScoreEstimator estimator;
  estimator.Build(HouseholdRatings());
  const ScoreEstimate noise =
      estimator.Estimate(ComponentType::kActivity, "vacuuming the bedroom",
                         "makes a lot of noise");
  ASSERT_FALSE(noise.neighbours.empty());
  EXPECT_EQ(noise.neighbours[0].component,
            "vacuum cleaning the living room carpets");
  // Far above the concept's mean (0.47): it is as loud as the carpets.
  EXPECT_GT(noise.score, 0.65);
  EXPECT_LT(noise.uncertainty, 0.95);
  EXPECT_GT(noise.spread, 0);

  // The same words in another order and inflection: as good as a rating.
  const ScoreEstimate mowing = estimator.Estimate(
      ComponentType::kActivity, "lawn mowing", "makes a lot of noise");
  EXPECT_EQ(mowing.neighbours[0].component, "mowing the lawn");
  EXPECT_GT(mowing.score, 0.8);
  EXPECT_LT(mowing.uncertainty, 0.6);
  EXPECT_LT(mowing.uncertainty, noise.uncertainty);
}

TEST(ScoreEstimatorTest, AWordForAKindOfARatedThingBorrowsItsScores) {
  std::vector<RatedComponentScore> ratings;
  for (const auto& [object, rating] :
       std::vector<std::pair<std::string, int>>{{"knife", 10},
                                                {"scissors", 9},
                                                {"pillow", 1},
                                                {"blanket", 1},
                                                {"towel", 1}}) {
    ratings.push_back({ComponentType::kObject, object,
                       "can easily hurt someone",
                       ConceptScoreTable::RatingToScore(rating)});
  }
  ScoreEstimator estimator(WordNetOptions());
  estimator.Build(ratings);
  // No letter n-gram or word in common with "knife": WordNet knows a
  // cleaver is one.
  const ScoreEstimate cleaver = estimator.Estimate(
      ComponentType::kObject, "cleaver", "can easily hurt someone");
  ASSERT_FALSE(cleaver.neighbours.empty());
  EXPECT_EQ(cleaver.neighbours[0].component, "knife");
  EXPECT_GT(cleaver.score, 0.6);  // the concept's mean is 0.4

  ScoreEstimator without_senses;
  without_senses.Build(ratings);
  EXPECT_LT(without_senses
                .Estimate(ComponentType::kObject, "cleaver",
                          "can easily hurt someone")
                .score,
            cleaver.score);
}

TEST(ScoreEstimatorTest, UnrelatedWordsFallBackToTheConceptMeanAndSaySo) {
  ScoreEstimator estimator;
  estimator.Build(HouseholdRatings());
  const ScoreEstimate steel =
      estimator.Estimate(ComponentType::kObject, "steel mug", "is fragile");
  ASSERT_FALSE(steel.neighbours.empty());
  EXPECT_EQ(steel.neighbours[0].component, "mug");
  EXPECT_GT(steel.score, 0.7);

  const ScoreEstimate xylophone =
      estimator.Estimate(ComponentType::kObject, "xylophone", "is fragile");
  EXPECT_TRUE(xylophone.neighbours.empty());
  EXPECT_DOUBLE_EQ(xylophone.score, 0.5);  // the concept's mean
  EXPECT_DOUBLE_EQ(xylophone.uncertainty, 1.0);
  // The concept's own spread, and a rating's noise on top.
  EXPECT_NEAR(xylophone.spread,
              0.5 * std::sqrt(1 + ScoreEstimatorOptions().noise), 1e-9);

  // A concept nobody rated for the type: the middle, knowing nothing.
  const ScoreEstimate unrated =
      estimator.Estimate(ComponentType::kObject, "mug", "makes a lot of noise");
  EXPECT_DOUBLE_EQ(unrated.score, 0.5);
  EXPECT_DOUBLE_EQ(unrated.uncertainty, 1.0);

  // Types do not mix: no activity is rated for "is fragile".
  EXPECT_DOUBLE_EQ(
      estimator.Estimate(ComponentType::kActivity, "mug", "is fragile")
          .uncertainty,
      1.0);
}

TEST(ScoreEstimatorTest, AnExcludedComponentIsNeitherNeighbourNorMean) {
  ScoreEstimator estimator;
  estimator.Build(HouseholdRatings());
  const ScoreEstimate estimate =
      estimator.Estimate(ComponentType::kObject, "mug", "is fragile", "mug");
  for (const EstimateNeighbour& neighbour : estimate.neighbours) {
    EXPECT_NE(neighbour.component, "mug");
  }
  const ScoreEstimate rated =
      estimator.Estimate(ComponentType::kObject, "mug", "is fragile");
  EXPECT_EQ(rated.neighbours[0].component, "mug");
  EXPECT_GT(rated.score, 0.9);
  EXPECT_LT(rated.uncertainty, 0.5);
}

TEST(ScoreEstimatorTest, LeavingEachDatasetComponentOutBeatsTheNeighbourMean) {
  TaacoDataset dataset(ResolveDataDir(""));
  absl::StatusOr<std::vector<RatedComponentScore>> ratings =
      dataset.LoadRatedScores();
  ASSERT_TRUE(ratings.ok()) << ratings.status();
  ScoreEstimator regression;
  regression.Build(*ratings);
  ScoreEstimator neighbour_mean(NeighbourMeanOptions());
  neighbour_mean.Build(*ratings);
  ScoreEstimator with_wordnet(WordNetOptions());
  with_wordnet.Build(*ratings);
  const ScoreEstimator::Evaluation after =
      regression.EvaluateLeaveOneComponentOut();
  const ScoreEstimator::Evaluation before =
      neighbour_mean.EvaluateLeaveOneComponentOut();
  const ScoreEstimator::Evaluation wordnet =
      with_wordnet.EvaluateLeaveOneComponentOut();
  std::cout << "leave-one-component-out over " << after.pairs << " pairs\n"
            << "  neighbour mean: MAE " << before.estimator_mae << ", Spearman "
            << before.spearman << " (within concept "
            << before.spearman_within_concept << ")\n"
            << "  regression:     MAE " << after.estimator_mae << ", Spearman "
            << after.spearman << " (within concept "
            << after.spearman_within_concept << "), mean signed error "
            << after.mean_signed_error << ", errors within one spread "
            << after.within_one_spread << ", mean uncertainty "
            << after.mean_uncertainty << "\n"
            << "  with WordNet:   MAE " << wordnet.estimator_mae
            << ", Spearman " << wordnet.spearman << " (within concept "
            << wordnet.spearman_within_concept << "), mean signed error "
            << wordnet.mean_signed_error << ", errors within one spread "
            << wordnet.within_one_spread << "\n"
            << "  concept mean:   MAE " << after.concept_mean_mae << "\n";
  EXPECT_GT(after.pairs, 11000);
  EXPECT_EQ(after.pairs, before.pairs);
  EXPECT_LT(after.estimator_mae, 0.97 * before.estimator_mae);
  // Unbiased: a model must not read a systematic shift as evidence.
  EXPECT_LT(std::abs(after.mean_signed_error), 0.005);
  EXPECT_LT(after.estimator_mae, after.concept_mean_mae);
  EXPECT_GT(after.spearman, before.spearman);
  EXPECT_GT(after.spearman_within_concept,
            1.3 * before.spearman_within_concept);
  // The spread is an honest standard deviation: about two errors in three
  // fall within it.
  EXPECT_GT(after.within_one_spread, 0.55);
  EXPECT_LT(after.within_one_spread, 0.85);
  // WordNet's senses order the components better than their letters alone,
  // still unbiased.
  EXPECT_LT(wordnet.estimator_mae, after.estimator_mae);
  EXPECT_GT(wordnet.spearman_within_concept,
            1.1 * after.spearman_within_concept);
  EXPECT_LT(std::abs(wordnet.mean_signed_error), 0.005);
}

}  // namespace
}  // namespace taaco
