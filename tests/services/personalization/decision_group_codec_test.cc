// DecisionGroupCodec: the field-by-field record is protobuf's own, a group
// comes back whole and in order, and damage is DATA_LOSS, never a guess.
#include "services/personalization/decision_group_codec.h"

#include <string>
#include <vector>

#include "google/protobuf/util/message_differencer.h"
#include "google/protobuf/util/time_util.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

using google::protobuf::util::MessageDifferencer;
using google::protobuf::util::TimeUtil;

v1::Decision Decision(int n) {
  v1::Decision decision;
  decision.set_decision_id("d_" + std::to_string(n));
  *decision.mutable_decided_at() =
      TimeUtil::MillisecondsToTimestamp(1'700'000'000'000 + n);
  decision.set_caller_subject(n % 2 == 0 ? "robot-1" : "");
  v1::Task* task = decision.mutable_task();
  task->set_action("vacuuming the bedroom");
  task->set_activity("cleaning the floor");
  task->add_objects("vacuum cleaner");
  task->add_locations("bedroom");
  v1::StateVariable* asleep = decision.mutable_state()->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(n % 3 == 0);
  v1::PredictResponse* answer = decision.mutable_answer();
  answer->set_adaptation(v1::ADAPTATION_DO_LATER);
  answer->set_model_version(n);
  v1::AdaptationProbability* p = answer->add_probabilities();
  p->set_adaptation(v1::ADAPTATION_DO_LATER);
  p->set_probability(0.9);
  return decision;
}

std::string Serialized(const v1::Decision& decision) {
  std::string record;
  DecisionGroupCodec::SerializeRecord(
      decision.decision_id(),
      TimeUtil::TimestampToMilliseconds(decision.decided_at()),
      decision.caller_subject(), decision.task(), decision.state(),
      decision.answer(), record);
  return record;
}

TEST(DecisionGroupCodecTest, TheFieldByFieldRecordIsProtobufsOwn) {
  for (int n = 0; n < 4; ++n) {
    EXPECT_EQ(Serialized(Decision(n)),
              DecisionGroupCodec::RecordOf(Decision(n)))
        << n;
  }
}

TEST(DecisionGroupCodecTest, AGroupComesBackWholeInOrderAsTheUsers) {
  DecisionGroupCodec codec;
  std::vector<std::string> records;
  for (int n = 0; n < 5; ++n) records.push_back(Serialized(Decision(n)));
  const std::vector<absl::string_view> views(records.begin(), records.end());
  std::string stored;
  ASSERT_TRUE(codec.Encode(views, stored).ok());
  absl::StatusOr<std::vector<v1::Decision>> decoded =
      codec.Decode(stored, "grandpa");
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_EQ(decoded->size(), 5u);
  for (int n = 0; n < 5; ++n) {
    v1::Decision expected = Decision(n);
    expected.set_user_id("grandpa");
    expected.mutable_answer()->set_decision_id(expected.decision_id());
    EXPECT_TRUE(MessageDifferencer::Equals((*decoded)[n], expected)) << n;
  }
}

TEST(DecisionGroupCodecTest, DamagedGroupsAreDataLoss) {
  DecisionGroupCodec codec;
  const std::string record = Serialized(Decision(1));
  std::string stored;
  ASSERT_TRUE(codec.Encode({record}, stored).ok());
  for (const std::string& bytes :
       {std::string(), std::string("not zstd at all"),
        stored.substr(0, stored.size() - 3)}) {
    EXPECT_EQ(codec.Decode(bytes, "grandpa").status().code(),
              absl::StatusCode::kDataLoss);
  }
  // A flipped byte without a checksum to catch it may still decompress and
  // parse; then what comes back is whole decisions of that user.
  std::string flipped = stored;
  flipped[flipped.size() / 2] ^= 0x5a;
  absl::StatusOr<std::vector<v1::Decision>> decoded =
      codec.Decode(flipped, "grandpa");
  if (decoded.ok()) {
    for (const v1::Decision& decision : *decoded) {
      EXPECT_EQ(decision.user_id(), "grandpa");
    }
  } else {
    EXPECT_EQ(decoded.status().code(), absl::StatusCode::kDataLoss);
  }
  // The codec is still usable after a failure.
  absl::StatusOr<std::vector<v1::Decision>> again =
      codec.Decode(stored, "grandpa");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->size(), 1u);
}

}  // namespace
}  // namespace taaco
