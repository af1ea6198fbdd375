#ifndef TAACO_TESTS_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_TEST_SUPPORT_H_
#define TAACO_TESTS_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_TEST_SUPPORT_H_

// The concept-scoring service in-process behind a real gRPC server, for
// tests that drive it with a fake LLM endpoint.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/server/service_host.h"
#include "common/testing/fake_llm_server.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "services/concept_scoring/concept_scoring_service.h"

namespace taaco {

inline std::string TempDbPath(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      absl::StrCat("taaco_cs_test_", getpid(), "_", name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return (dir / "cache.db").string();
}

// The service behind a real gRPC server on a free loopback port.
class RunningService {
 public:
  RunningService(const std::string& db, ConceptScoringOptions options) {
    absl::StatusOr<std::unique_ptr<ScoreCache>> cache = ScoreCache::Open(db);
    EXPECT_TRUE(cache.ok()) << cache.status();
    service_ =
        std::make_unique<ConceptScoringService>(options, std::move(*cache));
    host_ = std::make_unique<ServiceHost>("concept-scoring-test");
    host_->AddService(service_.get(), "taaco.v1.ConceptScoring");
    EXPECT_TRUE(host_->Start("127.0.0.1:0", "").ok());
    channel_ = grpc::CreateChannel(absl::StrCat("127.0.0.1:", host_->port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::ConceptScoring::NewStub(channel_);
  }
  ~RunningService() { host_->Shutdown(0); }

  v1::ConceptScoring::Stub& stub() { return *stub_; }
  ConceptScoringService& service() { return *service_; }

  grpc::Status Score(const v1::ScoreRequest& request,
                     v1::ScoreResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::seconds(60));
    return stub_->Score(&context, request, response);
  }
  v1::GetStatsResponse Stats() {
    grpc::ClientContext context;
    v1::GetStatsResponse response;
    EXPECT_TRUE(
        stub_->GetStats(&context, v1::GetStatsRequest(), &response).ok());
    return response;
  }

 private:
  std::unique_ptr<ConceptScoringService> service_;
  std::unique_ptr<ServiceHost> host_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::ConceptScoring::Stub> stub_;
};

inline v1::ScoreRequest OneQuery(v1::ComponentType type,
                                 const std::string& component,
                                 const std::string& concept_text) {
  v1::ScoreRequest request;
  v1::ScoreQuery* query = request.add_queries();
  query->set_component_type(type);
  query->set_component(component);
  query->set_concept_text(concept_text);
  return request;
}

inline ConceptScoringOptions LlmOptions(
    const testing::FakeLlmServer& server,
    const std::string& model = "fake-model") {
  ConceptScoringOptions options;
  options.llm.base_url = server.base_url();
  options.llm.model = model;
  options.llm.request_timeout = absl::Seconds(5);
  options.llm.initial_backoff = absl::Milliseconds(20);
  options.llm.max_attempts = 3;
  options.trusted_scorers = {};
  return options;
}

}  // namespace taaco

#endif  // TAACO_TESTS_SERVICES_CONCEPT_SCORING_CONCEPT_SCORING_TEST_SUPPORT_H_
