// Each service binary starts on a free loopback port, reports SERVING through
// the standard health service, lists its services through server reflection
// (taaco-grpc-call's reflection client), answers methods, and
// shuts down cleanly on SIGTERM.
#include <cstdio>
#include <cstdlib>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/core/kernels/cpu_features.h"
#include "common/testing/service_process.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"
#include "tools/grpc_call/reflection_client.h"

namespace taaco {
namespace {

struct BinaryCase {
  std::string binary;
  std::string service;
  std::vector<std::string> methods;
};

void PrintTo(const BinaryCase& c, std::ostream* out) { *out << c.binary; }

class ServiceBinaryTest : public ::testing::TestWithParam<BinaryCase> {};

// Service names through server reflection (the grpcurl-style client).
std::set<std::string> ListServices(const std::string& address) {
  absl::StatusOr<std::vector<std::string>> services =
      ReflectionClient(
          grpc::CreateChannel(address, grpc::InsecureChannelCredentials()))
          .ListServices();
  EXPECT_TRUE(services.ok()) << services.status();
  if (!services.ok()) return {};
  return {services->begin(), services->end()};
}

// The method names reflection knows for a service, via its file descriptor.
std::set<std::string> ListMethods(const std::string& address,
                                  const std::string& service) {
  absl::StatusOr<std::vector<std::string>> methods =
      ReflectionClient(
          grpc::CreateChannel(address, grpc::InsecureChannelCredentials()))
          .DescribeService(service);
  EXPECT_TRUE(methods.ok()) << methods.status();
  std::set<std::string> names;
  if (!methods.ok()) return names;
  // "Name(Request) returns (Response)"
  for (const std::string& method : *methods) {
    names.insert(method.substr(0, method.find('(')));
  }
  return names;
}

TEST_P(ServiceBinaryTest, HealthReflectionAndCleanShutdown) {
  const BinaryCase& c = GetParam();
  auto process = testing::ServiceProcess::Start(c.binary);
  ASSERT_TRUE(process.ok()) << process.status();
  auto channel = grpc::CreateChannel((*process)->address(),
                                     grpc::InsecureChannelCredentials());
  ASSERT_TRUE(channel->WaitForConnected(std::chrono::system_clock::now() +
                                        std::chrono::seconds(10)));

  auto health = grpc::health::v1::Health::NewStub(channel);
  for (const std::string& name : {std::string(), c.service}) {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(name);
    grpc::health::v1::HealthCheckResponse response;
    ASSERT_TRUE(health->Check(&context, request, &response).ok()) << name;
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING)
        << name;
  }
  {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    request.set_service("no.such.Service");
    grpc::health::v1::HealthCheckResponse response;
    EXPECT_EQ(health->Check(&context, request, &response).error_code(),
              grpc::StatusCode::NOT_FOUND);
  }

  const std::set<std::string> services = ListServices((*process)->address());
  EXPECT_TRUE(services.count(c.service)) << c.service;
  EXPECT_TRUE(services.count("grpc.health.v1.Health"));
  EXPECT_TRUE(services.count("grpc.reflection.v1alpha.ServerReflection"));
  const std::set<std::string> methods =
      ListMethods((*process)->address(), c.service);
  for (const std::string& method : c.methods) {
    EXPECT_TRUE(methods.count(method)) << c.service << "/" << method;
  }
  EXPECT_EQ(methods.size(), c.methods.size());

  EXPECT_EQ((*process)->Stop(), 0);
}

// A kernel level the CPU lacks, or no level at all, stops the service at
// start-up with the reason; it never gets to run unsupported instructions.
TEST_P(ServiceBinaryTest, RefusesToStartWithKernelsTheCpuCannotRun) {
  const std::string binary =
      std::string(std::getenv("TAACO_BIN_DIR")) + "/" + GetParam().binary;
  const std::string work_dir = ::testing::TempDir();
  const std::string flags = " --listen=127.0.0.1:0 --db=" + work_dir + "/" +
                            GetParam().binary + ".db";
  const testing::CommandOutcome unknown =
      testing::RunCommand("TAACO_KERNELS=avx1024 " + binary + flags);
  EXPECT_EQ(unknown.exit_status, 1) << unknown.output;
  EXPECT_NE(unknown.output.find("unknown kernel level \\\"avx1024\\\""),
            std::string::npos)
      << unknown.output;
  for (kernels::KernelLevel level : kernels::kAllKernelLevels) {
    if (kernels::CpuFeatures::OfThisProcess().Supports(level)) continue;
    const testing::CommandOutcome lacking = testing::RunCommand(absl::StrCat(
        "TAACO_KERNELS=", kernels::KernelLevelName(level), " ", binary, flags));
    EXPECT_EQ(lacking.exit_status, 1) << lacking.output;
    EXPECT_NE(lacking.output.find(
                  "this CPU cannot run that level (missing: " +
                  kernels::CpuFeatures::OfThisProcess().MissingFor(level)),
              std::string::npos)
        << lacking.output;
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllThree, ServiceBinaryTest,
    ::testing::Values(
        BinaryCase{
            "taaco-concept-scoring",
            "taaco.v1.ConceptScoring",
            {"Score", "Embed", "ImportScores", "GetStats", "ListAuditEvents"}},
        BinaryCase{"taaco-personalization",
                   "taaco.v1.Personalization",
                   {"Predict", "PredictBatch", "Train", "GetModelInfo",
                    "DeleteModel", "RollbackModel", "UnpinModel", "TrainPrior",
                    "SuggestQuestions", "ListDecisions", "GetDecision",
                    "DeleteDecisions", "ListAuditEvents"}},
        BinaryCase{
            "taaco-feedback-ingest",
            "taaco.v1.FeedbackIngest",
            {"SubmitFeedback", "ListFeedback", "GetFeedback", "DeleteFeedback",
             "DeleteUser", "AddConcept", "GetVocabulary", "ImportPersona",
             "SetPriorConsent", "GetPriorConsent", "ListPriorContributors",
             "CorrectDecision", "ListCorrections", "ListAuditEvents"}}),
    [](const auto& info) {
      std::string name = info.param.binary.substr(6);
      for (char& ch : name) {
        if (ch == '-') ch = '_';
      }
      return name;
    });

TEST(ConceptScoringBinary, EmbedAnswersAndRejectsBadInput) {
  auto process = testing::ServiceProcess::Start("taaco-concept-scoring");
  ASSERT_TRUE(process.ok()) << process.status();
  auto stub = v1::ConceptScoring::NewStub(grpc::CreateChannel(
      (*process)->address(), grpc::InsecureChannelCredentials()));
  {
    grpc::ClientContext context;
    v1::EmbedRequest request;
    request.add_texts("is a fragile object");
    request.add_texts("steel mug");
    request.add_texts("mug");
    v1::EmbedResponse response;
    ASSERT_TRUE(stub->Embed(&context, request, &response).ok());
    EXPECT_EQ(response.embedder(), "hashed-char-ngram-256");
    ASSERT_EQ(response.embeddings_size(), 3);
    double norm = 0, mug_dot = 0;
    for (int i = 0; i < response.dimension(); ++i) {
      norm +=
          response.embeddings(0).values(i) * response.embeddings(0).values(i);
      mug_dot +=
          response.embeddings(1).values(i) * response.embeddings(2).values(i);
    }
    EXPECT_NEAR(norm, 1.0, 1e-5);
    EXPECT_GT(mug_dot, 0.4);  // "steel mug" is close to "mug"
  }
  {
    grpc::ClientContext context;
    v1::EmbedRequest request;
    request.add_texts("");
    v1::EmbedResponse response;
    const grpc::Status status = stub->Embed(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("texts[0]"), std::string::npos);
  }
  {
    grpc::ClientContext context;
    v1::ScoreRequest request;
    v1::ScoreResponse response;
    const grpc::Status status = stub->Score(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("queries"), std::string::npos);
  }
  EXPECT_EQ((*process)->Stop(), 0);
}

TEST(ConceptScoringBinary, HealthIsNotServingWhileTheCacheFileIsGone) {
  auto process = testing::ServiceProcess::Start("taaco-concept-scoring");
  ASSERT_TRUE(process.ok()) << process.status();
  auto health = grpc::health::v1::Health::NewStub(grpc::CreateChannel(
      (*process)->address(), grpc::InsecureChannelCredentials()));
  auto status_of = [&] {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    request.set_service("taaco.v1.ConceptScoring");
    grpc::health::v1::HealthCheckResponse response;
    EXPECT_TRUE(health->Check(&context, request, &response).ok());
    return response.status();
  };
  EXPECT_EQ(status_of(), grpc::health::v1::HealthCheckResponse::SERVING);
  const std::string db = (*process)->work_dir() + "/service.db";
  const std::string moved = db + ".moved";
  ASSERT_EQ(std::rename(db.c_str(), moved.c_str()), 0);
  absl::SleepFor(absl::Milliseconds(1600));  // the check runs every second
  EXPECT_EQ(status_of(), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  ASSERT_EQ(std::rename(moved.c_str(), db.c_str()), 0);
  absl::SleepFor(absl::Milliseconds(1600));
  EXPECT_EQ(status_of(), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ((*process)->Stop(), 0);
}

}  // namespace
}  // namespace taaco
