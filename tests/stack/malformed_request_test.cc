// Requests gRPC cannot parse, sent as raw bytes to every service: bytes
// that are not protobuf, and a well-formed message whose string field is
// not UTF-8. Each is INVALID_ARGUMENT saying what was wrong, never the
// INTERNAL or UNIMPLEMENTED without a message that clients retry or alert
// on; a well-formed request on the same channel still works.
#include <string>

#include "absl/strings/match.h"
#include "absl/synchronization/notification.h"
#include "common/util/data_dir.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/support/byte_buffer.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;

grpc::Status RawCall(const std::shared_ptr<grpc::Channel>& channel,
                     const std::string& method, const std::string& bytes) {
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(testing::In(10));
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  grpc::Status status;
  absl::Notification done;
  stub.UnaryCall(&context, method, grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) {
                   status = std::move(s);
                   done.Notify();
                 });
  done.WaitForNotification();
  return status;
}

TEST(MalformedRequestTest, UnparseableRequestsAreInvalidArgument) {
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  absl::StatusOr<std::unique_ptr<TaacoStack>> started =
      TaacoStack::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  const TaacoStack& stack = **started;
  const std::string token = testing::StackToken(stack, "operator");
  // Field 1 (a string in every one of these requests) holding 0xff 0xfe.
  const std::string not_utf8 = std::string("\x0a\x02\xff\xfe", 4);
  const std::string not_protobuf = "\xff\xff\xff\xff\xff\x01";
  struct Target {
    Service service;
    std::string method;
  };
  for (const Target& target :
       {Target{Service::kPersonalization, "/taaco.v1.Personalization/Predict"},
        Target{Service::kFeedback, "/taaco.v1.FeedbackIngest/SubmitFeedback"},
        Target{Service::kFeedback, "/taaco.v1.FeedbackIngest/ListFeedback"},
        Target{Service::kScoring, "/taaco.v1.ConceptScoring/Embed"}}) {
    const std::shared_ptr<grpc::Channel> channel =
        testing::StackChannel(stack, target.service, token, true);
    for (const std::string& bytes : {not_utf8, not_protobuf}) {
      const grpc::Status status = RawCall(channel, target.method, bytes);
      EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
          << target.method << ": " << status.error_code() << " "
          << status.error_message();
      EXPECT_TRUE(absl::StartsWith(status.error_message(), "request: "))
          << status.error_message();
    }
  }
  // The handlers' own answers are untouched: an empty ListFeedback names
  // its field.
  const grpc::Status empty =
      RawCall(testing::StackChannel(stack, Service::kFeedback, token, true),
              "/taaco.v1.FeedbackIngest/ListFeedback", "");
  EXPECT_EQ(empty.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(empty.error_message(), "user_id"))
      << empty.error_message();
}

}  // namespace
}  // namespace taaco
