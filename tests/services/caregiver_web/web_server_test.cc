// The caregiver app's server without a browser: the headers every answer
// carries, what the JSON API refuses before anything is forwarded, and how
// errors read.
#include "services/caregiver_web/web_server.h"

#include <memory>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/security/credentials.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "nlohmann/json.hpp"
#include "services/caregiver_web/caregiver_api.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

constexpr char kToken[] = "header.claims.signature";

// A server whose services are at a port nobody listens on.
class WebServerTest : public ::testing::Test {
 protected:
  void SetUp() override { Serve(WebServerOptions()); }

  void Serve(WebServerOptions options) {
    server_.reset();
    const std::string nowhere =
        absl::StrCat("127.0.0.1:", testing::ServiceProcess::ReserveFreePort());
    api_ = std::make_unique<CaregiverApi>(
        grpc::CreateChannel(nowhere, grpc::InsecureChannelCredentials()),
        grpc::CreateChannel(nowhere, grpc::InsecureChannelCredentials()),
        absl::Seconds(2));
    options.listen = "127.0.0.1:0";
    absl::StatusOr<std::unique_ptr<CaregiverWebServer>> server =
        CaregiverWebServer::Start(options, api_.get());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    client_ = std::make_unique<httplib::Client>("127.0.0.1", server_->port());
  }

  httplib::Result Call(const std::string& method, const std::string& body,
                       const std::string& content_type = "application/json",
                       const std::string& token = kToken) {
    httplib::Headers headers;
    if (!token.empty()) headers.emplace("Authorization", "Bearer " + token);
    return client_->Post(("/api/v1/" + method).c_str(), headers, body,
                         content_type.c_str());
  }

  static nlohmann::json Error(const httplib::Result& result) {
    return nlohmann::json::parse(result->body)["error"];
  }

  std::unique_ptr<CaregiverApi> api_;
  std::unique_ptr<CaregiverWebServer> server_;
  std::unique_ptr<httplib::Client> client_;
};

TEST_F(WebServerTest, EveryAnswerCarriesTheSecurityHeaders) {
  for (const char* path : {"/", "/app.js", "/app.css", "/no-such-page"}) {
    httplib::Result result = client_->Get(path);
    ASSERT_TRUE(result) << path;
    EXPECT_EQ(result->get_header_value("Content-Security-Policy"),
              CaregiverWebServer::kContentSecurityPolicy)
        << path;
    EXPECT_EQ(result->get_header_value("X-Content-Type-Options"), "nosniff");
    EXPECT_EQ(result->get_header_value("Referrer-Policy"), "no-referrer");
    EXPECT_EQ(result->get_header_value("X-Frame-Options"), "DENY");
    // Plain HTTP on loopback: no HSTS.
    EXPECT_FALSE(result->has_header("Strict-Transport-Security"));
  }
  EXPECT_EQ(client_->Get("/")->status, 200);
  EXPECT_TRUE(absl::StartsWith(
      client_->Get("/app.js")->get_header_value("Content-Type"),
      "text/javascript"));
  EXPECT_EQ(client_->Get("/no-such-page")->status, 404);
  const std::string csp = CaregiverWebServer::kContentSecurityPolicy;
  EXPECT_FALSE(absl::StrContains(csp, "unsafe-inline"));
  EXPECT_FALSE(absl::StrContains(csp, "unsafe-eval"));
  EXPECT_TRUE(absl::StrContains(csp, "frame-ancestors 'none'"));
  // The page loads its script and style from files, never inline.
  const std::string page = client_->Get("/")->body;
  EXPECT_TRUE(absl::StrContains(page, "<script src=\"app.js\" defer>"));
  EXPECT_FALSE(absl::StrContains(page, "<script>"));
  EXPECT_FALSE(absl::StrContains(page, "style=\""));
}

TEST_F(WebServerTest, TheApiNeedsABearerTokenAndAJsonBody) {
  httplib::Result anonymous =
      Call("Personalization/GetModelInfo", "{}", "application/json", "");
  ASSERT_TRUE(anonymous);
  EXPECT_EQ(anonymous->status, 401);
  EXPECT_EQ(Error(anonymous)["code"], "UNAUTHENTICATED");
  EXPECT_EQ(anonymous->get_header_value("Cache-Control"), "no-store");

  httplib::Result form = Call("Personalization/GetModelInfo", "user_id=x",
                              "application/x-www-form-urlencoded");
  ASSERT_TRUE(form);
  EXPECT_EQ(form->status, 415);

  httplib::Result forged = Call("Personalization/GetModelInfo", "{}",
                                "application/json", "not a token; really");
  ASSERT_TRUE(forged);
  EXPECT_EQ(forged->status, 401);

  httplib::Result unknown = Call("FeedbackIngest/DeleteUser", "{}");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);  // not forwarded by the app at all
  EXPECT_EQ(Error(unknown)["code"], "NOT_FOUND");

  httplib::Result get = client_->Get("/api/v1/Personalization/GetModelInfo");
  ASSERT_TRUE(get);
  EXPECT_EQ(get->status, 404);
}

TEST_F(WebServerTest, RequestsAreBoundedAndMalformedJsonNamesTheRequest) {
  WebServerOptions small;
  small.max_request_bytes = 4096;
  Serve(small);
  httplib::Result large =
      Call("Personalization/Predict",
           absl::StrCat("{\"userId\":\"", std::string(8192, 'x'), "\"}"));
  ASSERT_TRUE(large);
  EXPECT_EQ(large->status, 413);
  EXPECT_EQ(Error(large)["code"], "INVALID_ARGUMENT");

  for (const std::string body : {"{\"userId\": ", "{\"no_such_field\": 1}",
                                 "[1, 2]", "{\"userId\": \"\xff\"}"}) {
    httplib::Result malformed = Call("Personalization/GetModelInfo", body);
    ASSERT_TRUE(malformed) << body;
    EXPECT_EQ(malformed->status, 400) << body;
    EXPECT_EQ(Error(malformed)["code"], "INVALID_ARGUMENT") << body;
    EXPECT_EQ(Error(malformed)["field"], "request") << body;
  }
}

TEST_F(WebServerTest, UnreachableServicesAreUnavailableWithoutTheirAddress) {
  httplib::Result result =
      Call("Personalization/GetModelInfo", "{\"userId\": \"u\"}");
  ASSERT_TRUE(result);
  EXPECT_EQ(result->status, 503);
  EXPECT_EQ(Error(result)["code"], "UNAVAILABLE");
  EXPECT_FALSE(absl::StrContains(result->body, "127.0.0.1"));
}

TEST(WebServerStartTest, RefusesPlainHttpBeyondLoopbackAndHalfTls) {
  const CaregiverApi api(
      grpc::CreateChannel("127.0.0.1:1", grpc::InsecureChannelCredentials()),
      grpc::CreateChannel("127.0.0.1:1", grpc::InsecureChannelCredentials()));
  WebServerOptions open;
  open.listen = "0.0.0.0:0";
  EXPECT_EQ(CaregiverWebServer::Start(open, &api).status().code(),
            absl::StatusCode::kFailedPrecondition);
  WebServerOptions half;
  half.listen = "127.0.0.1:0";
  half.tls_cert = "/nonexistent/server.pem";
  EXPECT_EQ(CaregiverWebServer::Start(half, &api).status().code(),
            absl::StatusCode::kInvalidArgument);
  half.tls_key = "/nonexistent/server.key";
  EXPECT_EQ(CaregiverWebServer::Start(half, &api).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace taaco
