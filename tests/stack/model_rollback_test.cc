// A rollback across personalization replicas sharing PostgreSQL: taken by
// one, served by the other within the registry's refresh interval, pinned
// there too; an unknown version is NOT_FOUND on either.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/time/clock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

constexpr char kUser[] = "rollback-grandpa";

// Two personalization replicas sharing PostgreSQL: a rollback taken by one
// is served by the other within the registry's refresh interval.
TEST(ModelRollbackTest, OnOneReplicaIsServedByTheOther) {
  std::unique_ptr<testing::PersonalizationReplicas> stack =
      testing::StartPersonalizationReplicas(/*retrains_to=*/0);
  ASSERT_NE(stack, nullptr);
  v1::Personalization::Stub& on_first = *stack->personalization[0];
  v1::Personalization::Stub& on_second = *stack->personalization[1];
  v1::FeedbackIngest::Stub& feedback_stub = *stack->feedback_stub;

  // Two trainings: two stored versions (served or not).
  testing::GiveSmallVocabulary(feedback_stub, kUser);
  int count = 1;
  for (int round = 0; round < 2; ++round) {
    for (int i = 0; i < 3; ++i, ++count) {
      v1::SubmitFeedbackResponse response;
      ASSERT_TRUE(testing::Submit(feedback_stub,
                                  testing::SmallTask(kUser, 3 * round + i,
                                                     v1::ADAPTATION_DO_NOW),
                                  &response)
                      .ok());
    }
    const absl::Time deadline =
        absl::Now() + absl::Seconds(120 * testing::kSlowdown);
    while (absl::Now() < deadline) {
      const v1::ModelInfo info = testing::GetModelInfo(on_first, kUser);
      if (!info.versions().empty() &&
          info.versions(0).feedback_count() == count &&
          !info.training_in_progress()) {
        break;
      }
      absl::SleepFor(absl::Milliseconds(50));
    }
  }
  const v1::ModelInfo before = testing::GetModelInfo(on_second, kUser);
  ASSERT_GE(before.versions_size(), 2);
  const int64_t serving =
      testing::PredictSmallTask(on_second, kUser).model_version();
  ASSERT_EQ(serving, before.model_version());
  int64_t other = 0;
  for (const v1::ModelVersion& version : before.versions()) {
    if (version.version() != serving) other = version.version();
  }
  ASSERT_GT(other, 0);

  v1::ModelInfo rolled;
  ASSERT_TRUE(testing::RollbackModel(on_first, kUser, other, &rolled).ok());
  EXPECT_EQ(rolled.model_version(), other);
  EXPECT_TRUE(rolled.pinned());
  const absl::Time rolled_back = absl::Now();
  int64_t answered = serving;
  while (absl::Now() - rolled_back < absl::Seconds(10)) {
    answered = testing::PredictSmallTask(on_second, kUser).model_version();
    if (answered == other) break;
    absl::SleepFor(absl::Milliseconds(10));
  }
  const absl::Duration reached = absl::Now() - rolled_back;
  EXPECT_EQ(answered, other);
  EXPECT_LT(reached, absl::Seconds(1) * testing::kSlowdown) << reached;
  std::cout << "a rollback on one replica answered Predict on the other after "
            << absl::ToDoubleMilliseconds(reached) << " ms\n";
  const v1::ModelInfo there = testing::GetModelInfo(on_second, kUser);
  EXPECT_EQ(there.model_version(), other);
  EXPECT_TRUE(there.pinned());
  // Unknown there too.
  EXPECT_EQ(testing::RollbackModel(on_second, kUser, 999, &rolled).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

}  // namespace
}  // namespace taaco
