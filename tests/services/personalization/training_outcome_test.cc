// What a store keeps about a new model, and what a training that found
// nothing new reports.
#include "services/personalization/training_outcome.h"

#include "absl/time/clock.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(TrainingOutcomeTest, ANewModelsMetaCarriesItsTrainingAndConfig) {
  TrainingReport report;
  report.datapoints = 48;
  report.final_loss = 0.25;
  report.train_accuracy = 0.9;
  const int64_t before = absl::ToUnixMillis(absl::Now());
  const ModelMeta meta =
      TrainedModelMeta(report, /*feedback_count=*/12, ModelConfig::Default());
  EXPECT_EQ(meta.feedback_count, 12);
  EXPECT_EQ(meta.datapoints, 48);
  EXPECT_DOUBLE_EQ(meta.train_loss, 0.25);
  EXPECT_DOUBLE_EQ(meta.train_accuracy, 0.9);
  EXPECT_EQ(meta.config, ModelConfig::Default().ToString());
  EXPECT_GE(meta.trained_unix_ms, before);
  EXPECT_EQ(meta.version, 0);  // set when stored
}

TEST(TrainingOutcomeTest, AnUnchangedTrainingIsTheServingVersions) {
  ModelMeta serving;
  serving.version = 7;
  serving.feedback_count = 30;
  serving.datapoints = 90;
  serving.train_loss = 0.1;
  serving.train_accuracy = 0.95;
  serving.promoted = false;
  serving.rejection_reason = "a new prohibited-task error";
  const TrainingOutcome outcome = UnchangedOutcome(serving);
  EXPECT_TRUE(outcome.unchanged);
  ASSERT_TRUE(outcome.model_version.has_value());
  EXPECT_EQ(*outcome.model_version, 7);
  EXPECT_EQ(outcome.feedback_count, 30);
  EXPECT_EQ(outcome.report.datapoints, 90);
  EXPECT_DOUBLE_EQ(outcome.report.train_accuracy, 0.95);
  // A rejected candidate stays rejected, with its reason.
  EXPECT_FALSE(outcome.meta.promoted);
  EXPECT_EQ(outcome.meta.rejection_reason, "a new prohibited-task error");
}

}  // namespace
}  // namespace taaco
