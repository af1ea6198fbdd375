// taaco-demo: drives the three running services as their users would. What
// is not built yet is shown as the service answers it (UNIMPLEMENTED), never
// as canned output.
#include <chrono>
#include <cstdio>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

ABSL_FLAG(std::string, scoring_addr, "127.0.0.1:50051", "concept-scoring");
ABSL_FLAG(std::string, personalization_addr, "127.0.0.1:50052", "personalization");
ABSL_FLAG(std::string, feedback_addr, "127.0.0.1:50053", "feedback-ingest");

namespace {

std::shared_ptr<grpc::Channel> Connect(const std::string& address) {
  return grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
}

bool CheckHealth(const std::string& label, const std::string& address,
                 const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(Connect(address));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  const bool serving =
      status.ok() && response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
  std::printf("  %-16s %-16s %s\n", label.c_str(), address.c_str(),
              serving ? "SERVING" : status.error_message().c_str());
  return serving;
}

std::string CodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    default:
      return std::to_string(static_cast<int>(code));
  }
}

}  // namespace

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  const std::string scoring = absl::GetFlag(FLAGS_scoring_addr);
  const std::string personalization = absl::GetFlag(FLAGS_personalization_addr);
  const std::string feedback = absl::GetFlag(FLAGS_feedback_addr);

  std::printf("== health (grpc.health.v1)\n");
  bool healthy = CheckHealth("concept-scoring", scoring, "taaco.v1.ConceptScoring");
  healthy &= CheckHealth("personalization", personalization, "taaco.v1.Personalization");
  healthy &= CheckHealth("feedback-ingest", feedback, "taaco.v1.FeedbackIngest");
  if (!healthy) return 1;

  std::printf("\n== concept-scoring: Embed (embedded default embedder)\n");
  auto scoring_stub = taaco::v1::ConceptScoring::NewStub(Connect(scoring));
  taaco::v1::EmbedRequest embed;
  for (const char* text : {"mug", "steel mug", "electric drill",
                           "can easily hurt someone without intending to"}) {
    embed.add_texts(text);
  }
  taaco::v1::EmbedResponse embedded;
  grpc::ClientContext embed_context;
  const grpc::Status embed_status =
      scoring_stub->Embed(&embed_context, embed, &embedded);
  if (!embed_status.ok()) {
    std::printf("  Embed failed: %s\n", embed_status.error_message().c_str());
    return 1;
  }
  std::printf("  embedder %s, %d-d\n", embedded.embedder().c_str(), embedded.dimension());
  for (int i = 1; i < embedded.embeddings_size(); ++i) {
    double dot = 0;
    for (int d = 0; d < embedded.dimension(); ++d) {
      dot += embedded.embeddings(0).values(d) * embedded.embeddings(i).values(d);
    }
    std::printf("  cosine(\"%s\", \"%s\") = %.3f\n", embed.texts(0).c_str(),
                embed.texts(i).c_str(), dot);
  }

  std::printf("\n== calls whose implementation has not landed yet\n");
  {
    taaco::v1::ScoreRequest request;
    auto* query = request.add_queries();
    query->set_component_type(taaco::v1::COMPONENT_TYPE_OBJECT);
    query->set_component("coffee");
    query->set_concept_text("is a perishable item");
    taaco::v1::ScoreResponse response;
    grpc::ClientContext context;
    std::printf("  ConceptScoring.Score    -> %s\n",
                CodeName(scoring_stub->Score(&context, request, &response).error_code()).c_str());
  }
  {
    auto stub = taaco::v1::FeedbackIngest::NewStub(Connect(feedback));
    taaco::v1::GetVocabularyRequest request;
    request.set_user_id("personaA");
    taaco::v1::Vocabulary response;
    grpc::ClientContext context;
    std::printf("  FeedbackIngest.GetVocabulary -> %s\n",
                CodeName(stub->GetVocabulary(&context, request, &response).error_code()).c_str());
  }
  {
    auto stub = taaco::v1::Personalization::NewStub(Connect(personalization));
    taaco::v1::PredictRequest request;
    request.set_user_id("personaA");
    request.mutable_task()->set_action("watering house plants");
    taaco::v1::PredictResponse response;
    grpc::ClientContext context;
    std::printf("  Personalization.Predict -> %s\n",
                CodeName(stub->Predict(&context, request, &response).error_code()).c_str());
  }
  std::printf("\nThe model itself is measured offline by taaco-eval (see README).\n");
  return 0;
}
