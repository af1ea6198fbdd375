// ArenaMessageAllocator hands out empty messages on an arena, and reuses a
// released holder (with its arena) for the next call.
#include "common/server/arena_message_allocator.h"

#include <vector>

#include "gtest/gtest.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {
namespace {

using Allocator =
    ArenaMessageAllocator<v1::PredictRequest, v1::PredictResponse>;
using Holder = grpc::MessageHolder<v1::PredictRequest, v1::PredictResponse>;

TEST(ArenaMessageAllocatorTest, MessagesLiveOnAReusedArena) {
  Allocator allocator(/*max_pooled=*/2, /*block_bytes=*/1024);
  Holder* first = allocator.AllocateMessages();
  ASSERT_NE(first->request(), nullptr);
  ASSERT_NE(first->response(), nullptr);
  EXPECT_NE(first->request()->GetArena(), nullptr);
  EXPECT_EQ(first->request()->GetArena(), first->response()->GetArena());
  // More than the first block holds, so that Reset has blocks to free.
  for (int i = 0; i < 200; ++i) {
    v1::StateVariable* variable =
        first->request()->mutable_state()->add_variables();
    variable->set_name("a state variable name longer than SSO");
  }
  first->response()->set_model_version(7);
  first->Release();

  Holder* second = allocator.AllocateMessages();
  EXPECT_EQ(second, first);  // the pooled holder
  EXPECT_EQ(second->request()->state().variables_size(), 0);
  EXPECT_EQ(second->response()->model_version(), 0);
  second->Release();
}

TEST(ArenaMessageAllocatorTest, MoreCallsInFlightThanThePoolHolds) {
  Allocator allocator(/*max_pooled=*/2, /*block_bytes=*/1024);
  std::vector<Holder*> in_flight;
  for (int i = 0; i < 5; ++i) {
    in_flight.push_back(allocator.AllocateMessages());
    in_flight.back()->request()->set_user_id("user-" + std::to_string(i));
  }
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(in_flight[i]->request()->user_id(), "user-" + std::to_string(i));
    for (int j = 0; j < i; ++j) EXPECT_NE(in_flight[i], in_flight[j]);
  }
  // Two go back to the pool, three are freed; the next call gets a pooled
  // one.
  for (Holder* holder : in_flight) holder->Release();
  Holder* again = allocator.AllocateMessages();
  EXPECT_TRUE(again == in_flight[0] || again == in_flight[1]);
  again->Release();
}

}  // namespace
}  // namespace taaco
