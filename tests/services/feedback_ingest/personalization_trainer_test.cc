// PersonalizationTrainer against gRPC's generated mock of personalization:
// what it asks for, and that nothing is asked once it was cancelled.
#include "services/feedback_ingest/personalization_trainer.h"

#include <chrono>
#include <thread>

#include "absl/synchronization/notification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "taaco/v1/personalization_mock.grpc.pb.h"

namespace taaco {
namespace {

using ::testing::_;
using ::testing::Invoke;
using ::testing::Return;

TEST(PersonalizationTrainerTest, AsksToWaitForTheModelWithinTheDeadline) {
  v1::MockPersonalizationStub personalization;
  PersonalizationTrainer trainer(&personalization, absl::Seconds(60));
  EXPECT_CALL(personalization, Train(_, _, _))
      .WillOnce(Invoke([](grpc::ClientContext* context,
                          const v1::TrainRequest& request, v1::TrainResponse*) {
        EXPECT_EQ(request.user_id(), "u1");
        EXPECT_TRUE(request.wait());
        const auto left =
            context->deadline() - std::chrono::system_clock::now();
        EXPECT_GT(left, std::chrono::seconds(50));
        EXPECT_LE(left, std::chrono::seconds(60));
        return grpc::Status::OK;
      }))
      .WillOnce(Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  EXPECT_TRUE(trainer.Train("u1").ok());
  EXPECT_EQ(trainer.Train("u1").code(), absl::StatusCode::kUnavailable);
}

TEST(PersonalizationTrainerTest, AfterCancelAllNothingMoreIsAsked) {
  v1::MockPersonalizationStub personalization;
  PersonalizationTrainer trainer(&personalization, absl::Seconds(60));
  absl::Notification asked, released;
  EXPECT_CALL(personalization, Train(_, _, _))
      .WillOnce(Invoke([&](grpc::ClientContext*, const v1::TrainRequest&,
                           v1::TrainResponse*) {
        asked.Notify();
        released.WaitForNotification();
        return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled");
      }));
  absl::Status in_flight;
  std::thread caller([&] { in_flight = trainer.Train("u1"); });
  asked.WaitForNotification();
  trainer.CancelAll();
  released.Notify();
  caller.join();
  EXPECT_FALSE(in_flight.ok());
  // Fails at once, without a call.
  EXPECT_EQ(trainer.Train("u2").code(), absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace taaco
