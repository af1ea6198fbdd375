// Two feedback-ingest binaries sharing one throwaway PostgreSQL server: a
// caregiver app's retry through the other replica is recognised, what one
// replica wrote the other serves at once, and killing one replica (SIGKILL)
// loses nothing it acknowledged.
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/testing/postgres_server.h"
#include "common/testing/service_process.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::ServiceProcess;

std::unique_ptr<ServiceProcess> StartReplica(const std::string& url) {
  // No personalization: retrains wait in the shared outbox.
  absl::StatusOr<std::unique_ptr<ServiceProcess>> replica =
      ServiceProcess::Start(
          "taaco-feedback-ingest",
          {absl::StrCat("--db=", url), "--personalization_addr=127.0.0.1:1"});
  EXPECT_TRUE(replica.ok()) << replica.status();
  return replica.ok() ? std::move(*replica) : nullptr;
}

std::unique_ptr<v1::FeedbackIngest::Stub> StubOf(const ServiceProcess& p) {
  return v1::FeedbackIngest::NewStub(
      grpc::CreateChannel(p.address(), grpc::InsecureChannelCredentials()));
}

TEST(FeedbackReplicasTest, ReplicasOnOneDatabaseActAsOneService) {
  absl::StatusOr<std::unique_ptr<testing::PostgresServer>> server =
      testing::PostgresServer::Start();
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::string> url = (*server)->CreateDatabase("feedback");
  ASSERT_TRUE(url.ok()) << url.status();
  std::unique_ptr<ServiceProcess> first = StartReplica(*url);
  std::unique_ptr<ServiceProcess> second = StartReplica(*url);
  ASSERT_NE(first, nullptr);
  ASSERT_NE(second, nullptr);
  auto via_first = StubOf(*first);
  auto via_second = StubOf(*second);

  const std::string user = "shared-user";
  testing::GiveSmallVocabulary(*via_first, user);
  // The same submission through each replica: stored once.
  const v1::SubmitFeedbackRequest task =
      testing::SmallTask(user, 1, v1::ADAPTATION_REMIND);
  v1::SubmitFeedbackResponse original, retried;
  ASSERT_TRUE(testing::Submit(*via_first, task, &original).ok());
  ASSERT_TRUE(testing::Submit(*via_second, task, &retried).ok());
  EXPECT_FALSE(original.duplicate());
  EXPECT_TRUE(retried.duplicate());
  EXPECT_EQ(retried.feedback_id(), original.feedback_id());

  // A concept added through one replica is in the vocabulary the other
  // validates against.
  {
    v1::AddConceptRequest request;
    request.set_user_id(user);
    request.mutable_definition()->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    request.mutable_definition()->set_concept_text("is heavy");
    grpc::ClientContext context;
    v1::Vocabulary vocabulary;
    ASSERT_TRUE(via_second->AddConcept(&context, request, &vocabulary).ok());
  }
  v1::SubmitFeedbackRequest heavy =
      testing::SmallTask(user, 2, v1::ADAPTATION_DO_LATER);
  heavy.mutable_preferences(0)->mutable_explanations(0)->set_concept_text(
      "is heavy");
  v1::SubmitFeedbackResponse stored;
  ASSERT_TRUE(testing::Submit(*via_first, heavy, &stored).ok());

  // Acknowledged submissions through a replica that is then killed are all
  // there, through the other.
  std::vector<std::string> acknowledged = {original.feedback_id(),
                                           stored.feedback_id()};
  for (int i = 3; i < 23; ++i) {
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(
        testing::Submit(*via_first,
                        testing::SmallTask(user, i, v1::ADAPTATION_DO_NOW),
                        &response)
            .ok());
    acknowledged.push_back(response.feedback_id());
  }
  first->Kill();
  absl::StatusOr<std::vector<v1::Feedback>> listed =
      testing::ListUserFeedback(*via_second, user);
  ASSERT_TRUE(listed.ok()) << listed.status();
  std::vector<std::string> ids;
  for (const v1::Feedback& record : *listed)
    ids.push_back(record.feedback_id());
  // The persona import's task first, then every acknowledged one in order.
  ASSERT_EQ(ids.size(), acknowledged.size() + 1);
  EXPECT_EQ(std::vector<std::string>(ids.begin() + 1, ids.end()), acknowledged);
  // A replica started afterwards serves the same.
  std::unique_ptr<ServiceProcess> third = StartReplica(*url);
  ASSERT_NE(third, nullptr);
  absl::StatusOr<std::vector<v1::Feedback>> relisted =
      testing::ListUserFeedback(*StubOf(*third), user);
  ASSERT_TRUE(relisted.ok()) << relisted.status();
  EXPECT_EQ(relisted->size(), listed->size());
}

}  // namespace
}  // namespace taaco
