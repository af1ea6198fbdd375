// ConceptTextEmbedder offline and against a fake embeddings endpoint:
// vectors are cached by text and unit length, and vectors that cannot be
// used (zero, or another width than the cached ones) are refused.
#include "services/concept_scoring/concept_text_embedder.h"

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "common/testing/fake_llm_server.h"
#include "gtest/gtest.h"
#include "tests/services/concept_scoring/concept_scoring_test_support.h"

namespace taaco {
namespace {

using testing::FakeLlmServer;
using testing::FakeReply;
using Texts = google::protobuf::RepeatedPtrField<std::string>;

Texts Of(std::vector<std::string> texts) {
  Texts out;
  for (std::string& text : texts) out.Add(std::move(text));
  return out;
}

double Norm(const v1::Embedding& embedding) {
  double sum = 0;
  for (float v : embedding.values()) sum += static_cast<double>(v) * v;
  return std::sqrt(sum);
}

std::unique_ptr<ScoreCache> Cache(const std::string& name) {
  absl::StatusOr<std::unique_ptr<ScoreCache>> cache =
      ScoreCache::Open(TempDbPath(name));
  EXPECT_TRUE(cache.ok()) << cache.status();
  return *std::move(cache);
}

TEST(ConceptTextEmbedderTest, OfflineVectorsAreTheHashedEmbeddersOwn) {
  std::unique_ptr<ScoreCache> cache = Cache("embed_offline");
  ConceptTextEmbedder embedder(OpenAiClientOptions(), cache.get());
  v1::EmbedResponse first, second;
  ASSERT_TRUE(embedder.Embed(Of({"is fragile", "makes noise"}), first).ok());
  ASSERT_TRUE(embedder.Embed(Of({"is fragile"}), second).ok());
  ASSERT_EQ(first.embeddings_size(), 2);
  EXPECT_EQ(first.embeddings(0).values_size(), first.dimension());
  EXPECT_NEAR(Norm(first.embeddings(0)), 1.0, 1e-4);
  EXPECT_EQ(first.embeddings(0).values(3), second.embeddings(0).values(3));
  EXPECT_EQ(cache->embedding_count(), 0);  // not worth caching
}

class RemoteEmbedderTest : public ::testing::Test {
 protected:
  RemoteEmbedderTest()
      : server_([this](const std::string&, const nlohmann::json& body) {
          absl::MutexLock lock(&mutex_);
          std::vector<std::vector<float>> vectors;
          for (size_t i = 0; i < body["input"].size(); ++i) {
            vectors.push_back(next_);
          }
          return FakeReply::Embeddings(vectors);
        }) {}
  void SetUp() override { ASSERT_TRUE(server_.Start().ok()); }

  OpenAiClientOptions Options() {
    OpenAiClientOptions options;
    options.base_url = server_.base_url();
    options.model = "fake-embedder";
    options.max_attempts = 1;
    return options;
  }

  // What the endpoint answers for every text.
  void Answer(std::vector<float> vector) {
    absl::MutexLock lock(&mutex_);
    next_ = std::move(vector);
  }

  absl::Mutex mutex_;
  std::vector<float> next_ ABSL_GUARDED_BY(mutex_) = {3, 4};
  FakeLlmServer server_;
};

TEST_F(RemoteEmbedderTest, VectorsAreUnitLengthAndAskedOnce) {
  std::unique_ptr<ScoreCache> cache = Cache("embed_remote");
  ConceptTextEmbedder embedder(Options(), cache.get());
  for (int round = 0; round < 2; ++round) {
    v1::EmbedResponse response;
    ASSERT_TRUE(embedder.Embed(Of({"Is  Fragile"}), response).ok());
    EXPECT_EQ(response.embedder(), "fake-embedder");
    EXPECT_EQ(response.dimension(), 2);
    EXPECT_FLOAT_EQ(response.embeddings(0).values(0), 0.6f);
    EXPECT_FLOAT_EQ(response.embeddings(0).values(1), 0.8f);
  }
  // The second round, and the same text spelt otherwise, hit the cache.
  v1::EmbedResponse normalized;
  ASSERT_TRUE(embedder.Embed(Of({"is fragile"}), normalized).ok());
  EXPECT_EQ(server_.requests(), 1);
}

TEST_F(RemoteEmbedderTest, UnusableVectorsAreUnavailableAndNotCached) {
  std::unique_ptr<ScoreCache> cache = Cache("embed_unusable");
  ConceptTextEmbedder embedder(Options(), cache.get());
  Answer({0, 0});
  v1::EmbedResponse zero;
  EXPECT_EQ(embedder.Embed(Of({"is fragile"}), zero).code(),
            absl::StatusCode::kUnavailable);
  EXPECT_EQ(cache->embedding_count(), 0);
  Answer({1, 0});
  v1::EmbedResponse cached;
  ASSERT_TRUE(embedder.Embed(Of({"is fragile"}), cached).ok());
  // The endpoint now answers another width than the cached vector's.
  Answer({1, 0, 0});
  v1::EmbedResponse mixed;
  EXPECT_EQ(embedder.Embed(Of({"is fragile", "makes noise"}), mixed).code(),
            absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace taaco
