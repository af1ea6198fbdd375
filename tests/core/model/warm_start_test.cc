// Training that does not start from scratch: warm retraining after new
// feedback, and user models that start from a population prior, on
// synthetic users built here.
#include <algorithm>

#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

ModelConfig SmallConfig() {
  ModelConfig config = testing::OverfitConfig();
  config.max_epochs = 60;
  config.seed = 5;
  return config;
}

double AccuracyOn(const ServedModel& model,
                  const std::vector<Datapoint>& points,
                  const ConceptScoreTable& scores) {
  int correct = 0;
  for (const Datapoint& point : points) {
    absl::StatusOr<Prediction> prediction =
        model.Predict(point.task, point.state, scores);
    EXPECT_TRUE(prediction.ok()) << prediction.status();
    correct += prediction.ok() && prediction->adaptation == point.label;
  }
  return double(correct) / points.size();
}

class WarmStartTest : public ::testing::Test {
 protected:
  void SetUp() override {
    user_ = testing::MakeSyntheticUser();
    auto points = ExpandForTraining(user_.feedback, user_.vocabulary);
    ASSERT_TRUE(points.ok()) << points.status();
    points_ = *points;
  }

  std::unique_ptr<const ServedModel> Serve(const ModelTrainer& trainer) {
    auto served = ServedModel::FromSnapshot(trainer.snapshot(), &embedder_);
    EXPECT_TRUE(served.ok()) << served.status();
    return *std::move(served);
  }

  testing::SyntheticUser user_;
  std::vector<Datapoint> points_;
  HashedNgramEmbedder embedder_;
};

// Half the feedback first, then all of it as a warm retrain with a fifth
// of the epochs: the model predicts all its training feedback at least as
// well as one trained on all of it from scratch. (Restarting Adam instead
// of continuing its moments fails this: 0.75.)
TEST_F(WarmStartTest, AWarmRetrainFitsItsFeedbackAtLeastAsWellAsFromScratch) {
  const std::vector<TaskFeedback> first_half(
      user_.feedback.begin(),
      user_.feedback.begin() + user_.feedback.size() / 2);
  auto half_points = ExpandForTraining(first_half, user_.vocabulary);
  ASSERT_TRUE(half_points.ok());

  auto warm = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(warm.ok());
  ASSERT_TRUE((*warm)->Train(*half_points, user_.scores).ok());
  const std::string before = (*warm)->Serialize();
  auto retrained = (*warm)->Train(
      points_, user_.scores, DefaultStateConflicts(),
      {.from_current_weights = true, .epochs = SmallConfig().max_epochs / 5});
  ASSERT_TRUE(retrained.ok()) << retrained.status();
  EXPECT_EQ(retrained->epochs, SmallConfig().max_epochs / 5);
  EXPECT_NE((*warm)->Serialize(), before);

  auto scratch =
      ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(scratch.ok());
  ASSERT_TRUE((*scratch)->Train(points_, user_.scores).ok());

  const double warm_accuracy =
      AccuracyOn(*Serve(**warm), points_, user_.scores);
  const double scratch_accuracy =
      AccuracyOn(*Serve(**scratch), points_, user_.scores);
  EXPECT_GE(warm_accuracy, scratch_accuracy);
  EXPECT_GE(warm_accuracy, 0.9);
}

// A warm start continues from the weights it has; from scratch forgets
// them: retraining from scratch on the same data gives the same model
// whatever came before, a warm retrain does not.
TEST_F(WarmStartTest, FromScratchForgetsAndAWarmStartRemembers) {
  auto a = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  auto b = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(a.ok() && b.ok());
  const std::vector<Datapoint> few(points_.begin(), points_.begin() + 4);
  ASSERT_TRUE((*a)->Train(few, user_.scores).ok());
  ASSERT_TRUE((*a)->Train(points_, user_.scores).ok());
  ASSERT_TRUE((*b)->Train(points_, user_.scores).ok());
  EXPECT_EQ((*a)->Serialize(), (*b)->Serialize());

  ASSERT_TRUE((*a)->Train(few, user_.scores).ok());
  ASSERT_TRUE((*a)->Train(points_, user_.scores, DefaultStateConflicts(),
                          {.from_current_weights = true})
                  .ok());
  EXPECT_NE((*a)->Serialize(), (*b)->Serialize());
}

// The prior knows "user is asleep" and "is a fragile object"; the new user
// has the state variables in another order, one the prior never saw, and a
// concept it never saw. The transplant keeps every weight but the state
// rows, which follow the names; the user's new concept and variable are
// inputs like any other, and fine-tuning on feedback that names the new
// concept makes the model explain with it.
TEST_F(WarmStartTest, AUserModelStartsFromThePriorWithItsOwnVocabulary) {
  auto prior = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(prior.ok());
  ASSERT_TRUE((*prior)->Train(points_, user_.scores).ok());

  Vocabulary vocabulary = user_.vocabulary;
  vocabulary.state_variables = {"weekend", "user is asleep",
                                "user is on a phone call"};
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)].push_back(
      "belongs to a treasured collection");
  ConceptScoreTable scores = user_.scores;
  std::vector<TaskFeedback> feedback = user_.feedback;
  for (TaskFeedback& task : feedback) {
    const std::string& object = task.task.objects[0];
    const bool fragile = *scores.Find(ComponentType::kObject, object,
                                      "is a fragile object") > 0.5;
    scores.Set(ComponentType::kObject, object,
               "belongs to a treasured collection", fragile ? 0.9 : 0.1);
    for (PreferenceLevel& level : task.levels) {
      for (ConceptPair& pair : level.explanations) {
        pair.concept_text = "belongs to a treasured collection";
      }
    }
  }
  auto user = ModelTrainer::FromPrior((*prior)->snapshot(), SmallConfig(),
                                      vocabulary, embedder_);
  ASSERT_TRUE(user.ok()) << user.status();
  const auto& from = (*prior)->snapshot().network.embedding().state_embedding();
  const auto& to = (*user)->snapshot().network.embedding().state_embedding();
  ASSERT_EQ(to.value.rows(), 3);
  EXPECT_EQ(to.value.row(0), from.value.row(2));  // weekend
  EXPECT_EQ(to.value.row(1), from.value.row(0));  // user is asleep
  EXPECT_EQ((*user)->snapshot().network.head_output().weight().value,
            (*prior)->snapshot().network.head_output().weight().value);
  EXPECT_EQ((*user)->snapshot().concept_texts.rows(),
            vocabulary.TotalConcepts());

  auto points = ExpandForTraining(feedback, vocabulary);
  ASSERT_TRUE(points.ok()) << points.status();
  auto report = (*user)->Train(*points, scores, DefaultStateConflicts(),
                               {.from_current_weights = true});
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->unmatched_explanations, 0);
  auto served = Serve(**user);
  EXPECT_GE(AccuracyOn(*served, *points, scores), 0.9);
  int named_new_concept = 0;
  for (const Datapoint& point : *points) {
    if (point.explanations.empty()) continue;
    auto prediction = served->Predict(point.task, point.state, scores, 1);
    ASSERT_TRUE(prediction.ok());
    named_new_concept += !prediction->explanations.empty() &&
                         prediction->explanations[0].pair.concept_text ==
                             "belongs to a treasured collection";
  }
  EXPECT_GT(named_new_concept, 0);
}

double SquaredDistance(const ModelSnapshot& a, const ModelSnapshot& b) {
  const auto from = a.network.Params();
  const auto to = b.network.Params();
  double distance = 0;
  for (size_t i = 0; i < from.size(); ++i) {
    distance += (from[i]->value - to[i]->value).squaredNorm();
  }
  return distance;
}

// A prior trained on half the tasks, then a user's model fine-tuned from it
// on the other half: with the anchor, the training ends nearer the prior
// than without, and still fits its feedback.
TEST_F(WarmStartTest, TheFirstTrainingFromThePriorStaysNearIt) {
  const size_t half = user_.feedback.size() / 2;
  auto prior_points =
      ExpandForTraining({user_.feedback.begin(), user_.feedback.begin() + half},
                        user_.vocabulary);
  auto user_points = ExpandForTraining(
      {user_.feedback.begin() + half, user_.feedback.end()}, user_.vocabulary);
  ASSERT_TRUE(prior_points.ok() && user_points.ok());
  auto prior = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(prior.ok());
  ASSERT_TRUE((*prior)->Train(*prior_points, user_.scores).ok());

  std::vector<double> distance;
  for (const double anchor : {0.0, 20.0}) {
    ModelConfig config = SmallConfig();
    config.prior_anchor = anchor;
    auto user = ModelTrainer::FromPrior((*prior)->snapshot(), config,
                                        user_.vocabulary, embedder_);
    ASSERT_TRUE(user.ok()) << user.status();
    ASSERT_TRUE((*user)
                    ->Train(*user_points, user_.scores, DefaultStateConflicts(),
                            {.from_current_weights = true})
                    .ok());
    distance.push_back(
        SquaredDistance((*prior)->snapshot(), (*user)->snapshot()));
    EXPECT_GE(AccuracyOn(*Serve(**user), *user_points, user_.scores), 0.9)
        << "anchor " << anchor;
  }
  EXPECT_LT(distance[1], 0.5 * distance[0]);
}

TEST_F(WarmStartTest, APriorOfAnotherShapeOrEmbedderIsRefused) {
  auto prior = ModelTrainer::Create(SmallConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(prior.ok());
  ModelConfig wider = SmallConfig();
  wider.ff_width = 128;
  EXPECT_EQ(ModelTrainer::FromPrior((*prior)->snapshot(), wider,
                                    user_.vocabulary, embedder_)
                .status()
                .code(),
            absl::StatusCode::kFailedPrecondition);
  HashedNgramEmbedder other(128);
  EXPECT_EQ(ModelTrainer::FromPrior((*prior)->snapshot(), SmallConfig(),
                                    user_.vocabulary, other)
                .status()
                .code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(ConservativeAdaptationTest, OnlyUnsureActionsBecomeReminders) {
  const std::array<double, kNumAdaptations> unsure_now = {0.55, 0.25, 0.1, 0.1};
  EXPECT_EQ(ConservativeAdaptation(unsure_now, 0.0), Adaptation::kDoNow);
  EXPECT_EQ(ConservativeAdaptation(unsure_now, 0.55), Adaptation::kDoNow);
  EXPECT_EQ(ConservativeAdaptation(unsure_now, 0.6), Adaptation::kRemind);
  const std::array<double, kNumAdaptations> unsure_later = {0.2, 0.4, 0.2, 0.2};
  EXPECT_EQ(ConservativeAdaptation(unsure_later, 0.5), Adaptation::kRemind);
  // Not acting is never overruled, however unsure.
  const std::array<double, kNumAdaptations> unsure_nothing = {0.2, 0.2, 0.2,
                                                              0.4};
  EXPECT_EQ(ConservativeAdaptation(unsure_nothing, 0.9), Adaptation::kNoAction);
  const std::array<double, kNumAdaptations> confident = {0.97, 0.01, 0.01,
                                                         0.01};
  EXPECT_EQ(ConservativeAdaptation(confident, 0.9), Adaptation::kDoNow);
}

}  // namespace
}  // namespace taaco
