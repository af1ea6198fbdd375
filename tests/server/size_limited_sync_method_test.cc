// WithRequestSizeLimits on a real gRPC server in this process: a limited
// synchronous method still answers as before within its limit, refuses a
// larger request before parsing it, and tells bytes that are no message of
// its type from a request its handler refuses.
#include "common/server/size_limited_sync_method.h"

#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/impl/client_unary_call.h"
#include "grpcpp/impl/rpc_method.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"

namespace taaco {
namespace {

constexpr size_t kLimit = 1024;

// ListAuditEvents limited to kLimit bytes; GetStats left as gRPC serves it.
class LimitedScoring final
    : public WithRequestSizeLimits<v1::ConceptScoring::Service> {
 public:
  LimitedScoring()
      : WithRequestSizeLimits(v1::ConceptScoring::service_full_name()) {
    LimitRequestBytes("ListAuditEvents", kLimit,
                      &LimitedScoring::ListAuditEvents);
  }

  grpc::Status ListAuditEvents(grpc::ServerContext* context,
                               const v1::ListAuditEventsRequest* request,
                               v1::ListAuditEventsResponse* response) override {
    absl::MutexLock lock(&mutex_);
    ++calls_;
    if (request->user_id() == "nobody") {
      return grpc::Status(grpc::StatusCode::NOT_FOUND, "user_id: unknown");
    }
    context->AddTrailingMetadata("x-seen", request->user_id());
    response->set_next_page_token(
        absl::StrCat(request->user_id(), "/", request->page_size()));
    return grpc::Status::OK;
  }

  grpc::Status GetStats(grpc::ServerContext* /*context*/,
                        const v1::GetStatsRequest* /*request*/,
                        v1::GetStatsResponse* response) override {
    response->set_queries(7);
    return grpc::Status::OK;
  }

  int calls() {
    absl::MutexLock lock(&mutex_);
    return calls_;
  }

 private:
  absl::Mutex mutex_;
  int calls_ ABSL_GUARDED_BY(mutex_) = 0;
};

class SizeLimitedSyncMethodTest : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(),
                             &port);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    channel_ = grpc::CreateChannel(absl::StrCat("127.0.0.1:", port),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::ConceptScoring::NewStub(channel_);
  }

  void TearDown() override { server_->Shutdown(); }

  grpc::Status List(const v1::ListAuditEventsRequest& request,
                    v1::ListAuditEventsResponse* response,
                    std::string* seen = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::seconds(10));
    grpc::Status status = stub_->ListAuditEvents(&context, request, response);
    if (seen != nullptr) {
      auto found = context.GetServerTrailingMetadata().find("x-seen");
      if (found != context.GetServerTrailingMetadata().end()) {
        *seen = std::string(found->second.data(), found->second.size());
      }
    }
    return status;
  }

  // The bytes as the request of `method`, sent synchronously (gRPC's
  // callback client reports races ThreadSanitizer cannot see through its
  // uninstrumented library).
  grpc::Status RawCall(const std::string& method, const std::string& bytes) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::seconds(10));
    grpc::Slice slice(bytes);
    const grpc::ByteBuffer request(&slice, 1);
    grpc::ByteBuffer response;
    const grpc::internal::RpcMethod rpc(method.c_str(),
                                        grpc::internal::RpcMethod::NORMAL_RPC);
    return grpc::internal::BlockingUnaryCall<grpc::ByteBuffer,
                                             grpc::ByteBuffer>(
        channel_.get(), rpc, &context, request, &response);
  }

  LimitedScoring service_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::ConceptScoring::Stub> stub_;
};

TEST_F(SizeLimitedSyncMethodTest, WithinTheLimitTheHandlerAnswersAsBefore) {
  v1::ListAuditEventsRequest request;
  request.set_user_id("ada");
  request.set_page_size(12);
  v1::ListAuditEventsResponse response;
  std::string seen;
  const grpc::Status status = List(request, &response, &seen);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.next_page_token(), "ada/12");
  EXPECT_EQ(seen, "ada");  // trailing metadata still reaches the client
  // Exactly at the limit is within it.
  request.set_user_id(std::string(kLimit - 5, 'u'));
  ASSERT_EQ(request.ByteSizeLong(), kLimit);
  EXPECT_TRUE(List(request, &response).ok());
  EXPECT_EQ(service_.calls(), 2);
  // A method left alone is served by gRPC as usual.
  grpc::ClientContext context;
  v1::GetStatsResponse stats;
  ASSERT_TRUE(stub_->GetStats(&context, {}, &stats).ok());
  EXPECT_EQ(stats.queries(), 7);
}

TEST_F(SizeLimitedSyncMethodTest, ALargerRequestIsRefusedUnparsed) {
  v1::ListAuditEventsRequest request;
  request.set_user_id(std::string(kLimit - 2, 'u'));
  ASSERT_EQ(request.ByteSizeLong(), kLimit + 1);
  v1::ListAuditEventsResponse response;
  grpc::Status status = List(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(status.error_message(),
            absl::StrCat("request: ", kLimit + 1,
                         " bytes; ListAuditEvents takes at most ", kLimit));
  // Far larger, of fields the method does not even have.
  const std::string padding(4 << 20, '\x01');
  status = RawCall("/taaco.v1.ConceptScoring/ListAuditEvents",
                   absl::StrCat("\x0a\x03"
                                "ada",
                                "\xfa\x3e\x80\x80\x80\x02", padding));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(service_.calls(), 0);
  // The channel serves the next call.
  request.set_user_id("ada");
  EXPECT_TRUE(List(request, &response).ok());
}

TEST_F(SizeLimitedSyncMethodTest, BytesThatAreNoRequestAreInvalidArgument) {
  for (const std::string& bytes :
       {std::string("\xff\xff\xff\xff\xff\x01"),
        // Field 1, a string, holding bytes that are not UTF-8.
        std::string("\x0a\x02\xff\xfe", 4)}) {
    const grpc::Status status =
        RawCall("/taaco.v1.ConceptScoring/ListAuditEvents", bytes);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(status.error_message(), kMalformedRequestMessage);
  }
  EXPECT_EQ(service_.calls(), 0);
  // No bytes at all are the empty request, which the handler sees.
  EXPECT_TRUE(RawCall("/taaco.v1.ConceptScoring/ListAuditEvents", "").ok());
  EXPECT_EQ(service_.calls(), 1);
}

TEST_F(SizeLimitedSyncMethodTest, TheHandlersRefusalsReachTheClient) {
  v1::ListAuditEventsRequest request;
  request.set_user_id("nobody");
  v1::ListAuditEventsResponse response;
  response.set_next_page_token("untouched");
  const grpc::Status status = List(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(status.error_message(), "user_id: unknown");
  EXPECT_EQ(response.next_page_token(), "untouched");
}

TEST(MethodIndexTest, FollowsTheProtosOrder) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EQ(MethodIndex(v1::ConceptScoring::service_full_name(), "Score"), 0);
  EXPECT_EQ(MethodIndex(v1::ConceptScoring::service_full_name(), "Embed"), 1);
  EXPECT_DEATH(MethodIndex(v1::ConceptScoring::service_full_name(), "Scor"),
               "no method Scor");
}

}  // namespace
}  // namespace taaco
