#include "services/concept_scoring/concept_scoring_service.h"

#include "absl/strings/str_cat.h"

namespace taaco {

grpc::Status ConceptScoringService::Embed(grpc::ServerContext* /*context*/,
                                          const v1::EmbedRequest* request,
                                          v1::EmbedResponse* response) {
  if (request->texts_size() == 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "texts: must not be empty"};
  }
  if (request->texts_size() > kMaxBatch) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            absl::StrCat("texts: at most ", kMaxBatch, " per call, got ",
                         request->texts_size())};
  }
  for (int i = 0; i < request->texts_size(); ++i) {
    const std::string& text = request->texts(i);
    if (text.empty() || text.size() > kMaxTextBytes) {
      return {grpc::StatusCode::INVALID_ARGUMENT,
              absl::StrCat("texts[", i, "]: must be 1-", kMaxTextBytes,
                           " bytes")};
    }
  }
  response->set_embedder(embedder_.name());
  response->set_dimension(embedder_.dimension());
  for (const std::string& text : request->texts()) {
    const std::vector<float> vector = embedder_.EmbedOne(text);
    auto* embedding = response->add_embeddings();
    embedding->mutable_values()->Add(vector.begin(), vector.end());
  }
  return grpc::Status::OK;
}

}  // namespace taaco
