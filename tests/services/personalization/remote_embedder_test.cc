// RemoteEmbedder against gRPC's generated mock of concept-scoring: texts go
// in batches of 1,024, and an answer a model cannot use (another embedder,
// another width, a NaN, too few vectors) is refused.
#include "services/personalization/remote_embedder.h"

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring_mock.grpc.pb.h"

namespace taaco {
namespace {

using ::testing::_;
using ::testing::Invoke;
using ::testing::Return;

// Answers every text with a vector of `width` values `value`, as `name`.
auto Answer(std::string name, int width, float value) {
  return [=](grpc::ClientContext*, const v1::EmbedRequest& request,
             v1::EmbedResponse* response) {
    response->set_embedder(name);
    response->set_dimension(width);
    for (int i = 0; i < request.texts_size(); ++i) {
      v1::Embedding* embedding = response->add_embeddings();
      for (int k = 0; k < width; ++k) embedding->add_values(value);
    }
    return grpc::Status::OK;
  };
}

TEST(RemoteEmbedderTest, AsksOnceForTheEmbedderThenInBatches) {
  v1::MockConceptScoringStub stub;
  std::vector<int> batch_sizes;
  EXPECT_CALL(stub, Embed(_, _, _))
      .WillRepeatedly(Invoke([&](grpc::ClientContext* context,
                                 const v1::EmbedRequest& request,
                                 v1::EmbedResponse* response) {
        batch_sizes.push_back(request.texts_size());
        return Answer("hashed", 4, 0.5f)(context, request, response);
      }));
  absl::StatusOr<std::unique_ptr<RemoteEmbedder>> embedder =
      RemoteEmbedder::Connect(&stub, absl::Seconds(5));
  ASSERT_TRUE(embedder.ok()) << embedder.status();
  EXPECT_EQ((*embedder)->name(), "hashed");
  EXPECT_EQ((*embedder)->dimension(), 4);
  const std::vector<std::string> texts(2500, "is fragile");
  absl::StatusOr<std::vector<std::vector<float>>> vectors =
      (*embedder)->Embed(texts);
  ASSERT_TRUE(vectors.ok()) << vectors.status();
  EXPECT_EQ(vectors->size(), 2500u);
  EXPECT_THAT(batch_sizes, ::testing::ElementsAre(1, 1024, 1024, 452));
}

TEST(RemoteEmbedderTest, AnswersAModelCannotUseAreRefused) {
  const std::vector<std::function<grpc::Status(
      grpc::ClientContext*, const v1::EmbedRequest&, v1::EmbedResponse*)>>
      unusable = {
          Answer("another embedder", 4, 0.5f),
          Answer("hashed", 3, 0.5f),
          Answer("hashed", 4, std::nanf("")),
          [](grpc::ClientContext*, const v1::EmbedRequest&,
             v1::EmbedResponse* response) {
            response->set_embedder("hashed");
            response->set_dimension(4);
            return grpc::Status::OK;  // no vectors at all
          },
      };
  for (size_t i = 0; i < unusable.size(); ++i) {
    v1::MockConceptScoringStub stub;
    EXPECT_CALL(stub, Embed(_, _, _))
        .WillOnce(Invoke(Answer("hashed", 4, 0.5f)))
        .WillOnce(Invoke(unusable[i]));
    absl::StatusOr<std::unique_ptr<RemoteEmbedder>> embedder =
        RemoteEmbedder::Connect(&stub, absl::Seconds(5));
    ASSERT_TRUE(embedder.ok()) << embedder.status();
    EXPECT_FALSE((*embedder)->Embed({"is fragile"}).ok()) << i;
  }
}

TEST(RemoteEmbedderTest, AnUnreachableServiceIsUnavailable) {
  v1::MockConceptScoringStub stub;
  EXPECT_CALL(stub, Embed(_, _, _))
      .WillOnce(Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  EXPECT_EQ(RemoteEmbedder::Connect(&stub, absl::Seconds(5)).status().code(),
            absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace taaco
