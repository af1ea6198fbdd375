#ifndef TAACO_TESTS_STACK_IN_PROCESS_SERVICES_H_
#define TAACO_TESTS_STACK_IN_PROCESS_SERVICES_H_

// The three services in one process over SQLite files in a temporary
// folder, wired as deployed (personalization trains from feedback-ingest and
// scores from concept-scoring; DeleteUser deletes the model): what the RPC
// fuzzers and the concurrency stress test drive, so that sanitizers see
// every thread. concept-scoring and personalization serve in-process;
// feedback-ingest on a loopback port, because the two call each other.
// Retrains are not scheduled (callers Train themselves).
#include <memory>
#include <string>

#include "common/server/service_host.h"
#include "grpcpp/grpcpp.h"
#include "services/concept_scoring/concept_scoring_service.h"
#include "services/feedback_ingest/feedback_ingest_service.h"
#include "services/personalization/personalization_service.h"

namespace taaco::testing {

class InProcessServices {
 public:
  // Starts all three; kUser gets a small vocabulary built here
  // and a model trained from two pieces of feedback.
  InProcessServices();
  ~InProcessServices();

  v1::ConceptScoring::Stub& scoring() { return *scoring_stub_; }
  v1::FeedbackIngest::Stub& feedback() { return *feedback_stub_; }
  v1::Personalization::Stub& personalization() {
    return *personalization_stub_;
  }
  ConceptScoringService& scoring_service() { return *scoring_; }
  // The channels the stubs above use (plaintext, no tokens: the services
  // here check none).
  std::shared_ptr<grpc::Channel> feedback_channel() const {
    return feedback_channel_;
  }
  std::shared_ptr<grpc::Channel> personalization_channel() const {
    return personalization_channel_;
  }

  static constexpr char kUser[] = "trained-user";

 private:
  std::string directory_;
  std::unique_ptr<ConceptScoringService> scoring_;
  std::unique_ptr<grpc::Server> scoring_server_;
  std::unique_ptr<v1::ConceptScoring::Stub> scoring_stub_;
  std::unique_ptr<FeedbackStore> feedback_store_;
  std::unique_ptr<RetrainScheduler> scheduler_;
  std::unique_ptr<FeedbackIngestService> feedback_;
  std::unique_ptr<ServiceHost> feedback_host_;
  std::shared_ptr<grpc::Channel> feedback_channel_;
  std::unique_ptr<v1::FeedbackIngest::Stub> feedback_stub_;
  std::unique_ptr<ModelStore> model_store_;
  std::unique_ptr<DecisionJournal> journal_;
  std::unique_ptr<PersonalizationService> personalization_;
  std::unique_ptr<grpc::Server> personalization_server_;
  std::shared_ptr<grpc::Channel> personalization_channel_;
  std::unique_ptr<v1::Personalization::Stub> personalization_stub_;
};

// Parses `data` (after its first byte) as a `Request`; false if it is not one.
template <typename Request>
bool ParseRequest(const uint8_t* data, size_t size, Request& request) {
  return size >= 1 &&
         request.ParseFromArray(data + 1, static_cast<int>(size - 1));
}

}  // namespace taaco::testing

#endif  // TAACO_TESTS_STACK_IN_PROCESS_SERVICES_H_
