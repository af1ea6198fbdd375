// RemoteFeedbackSource against gRPC's generated mock of feedback-ingest:
// every page is read, in order, and a dependency's failure is reported as
// what it means to a retrain.
#include "services/personalization/remote_training_sources.h"

#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "taaco/v1/feedback_ingest_mock.grpc.pb.h"

namespace taaco {
namespace {

using ::testing::_;
using ::testing::DoAll;
using ::testing::ElementsAre;
using ::testing::Invoke;
using ::testing::Return;
using ::testing::SetArgPointee;

v1::Feedback Record(const std::string& id, const std::string& action,
                    const std::string& decision_id = "") {
  v1::Feedback record;
  record.set_feedback_id(id);
  record.set_decision_id(decision_id);
  v1::Task* task = record.mutable_task();
  task->set_action(action);
  task->set_activity("housework");
  task->add_objects("broom");
  task->add_locations("hall");
  record.add_preferences()->set_adaptation(v1::ADAPTATION_REMIND);
  return record;
}

class RemoteFeedbackSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    v1::Vocabulary vocabulary;
    vocabulary.add_state_variables("user is asleep");
    ON_CALL(stub_, GetVocabulary(_, _, _))
        .WillByDefault(
            DoAll(SetArgPointee<2>(vocabulary), Return(grpc::Status::OK)));
  }

  ::testing::NiceMock<v1::MockFeedbackIngestStub> stub_;
  RemoteFeedbackSource source_{&stub_};
};

TEST_F(RemoteFeedbackSourceTest, ReadsEveryPageInOrder) {
  std::vector<std::string> tokens_asked;
  EXPECT_CALL(stub_, ListFeedback(_, _, _))
      .Times(2)
      .WillRepeatedly(Invoke([&](grpc::ClientContext*,
                                 const v1::ListFeedbackRequest& request,
                                 v1::ListFeedbackResponse* page) {
        EXPECT_EQ(request.user_id(), "u1");
        tokens_asked.push_back(request.page_token());
        if (request.page_token().empty()) {
          *page->add_feedback() = Record("fb_1", "sweeping the hall");
          *page->add_feedback() = Record("fb_2", "mopping the hall", "d_9");
          page->set_next_page_token("after fb_2");
        } else {
          *page->add_feedback() = Record("fb_3", "dusting the hall");
        }
        return grpc::Status::OK;
      }));
  absl::StatusOr<UserFeedback> feedback = source_.Read("u1");
  ASSERT_TRUE(feedback.ok()) << feedback.status();
  EXPECT_THAT(tokens_asked, ElementsAre("", "after fb_2"));
  EXPECT_THAT(feedback->feedback_ids, ElementsAre("fb_1", "fb_2", "fb_3"));
  EXPECT_THAT(feedback->corrects_decision, ElementsAre(false, true, false));
  ASSERT_EQ(feedback->tasks.size(), 3u);
  EXPECT_EQ(feedback->tasks[2].task.action, "dusting the hall");
  EXPECT_THAT(feedback->vocabulary.state_variables,
              ElementsAre("user is asleep"));
}

TEST_F(RemoteFeedbackSourceTest, ADependencyThatIsDownOrSlowIsUnavailable) {
  EXPECT_CALL(stub_, GetVocabulary(_, _, _))
      .WillOnce(
          Return(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "slow")));
  absl::StatusOr<UserFeedback> slow = source_.Read("u1");
  EXPECT_EQ(slow.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_TRUE(absl::StartsWith(slow.status().message(),
                               "feedback-ingest GetVocabulary: "))
      << slow.status();
}

TEST_F(RemoteFeedbackSourceTest, OtherFailuresKeepTheirCode) {
  EXPECT_CALL(stub_, ListFeedback(_, _, _))
      .WillOnce(Return(
          grpc::Status(grpc::StatusCode::PERMISSION_DENIED, "not yours")));
  absl::StatusOr<UserFeedback> refused = source_.Read("u1");
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_TRUE(absl::StrContains(refused.status().message(), "ListFeedback"));
}

TEST_F(RemoteFeedbackSourceTest, PriorContributorsAreEveryPagesUsers) {
  EXPECT_CALL(stub_, ListPriorContributors(_, _, _))
      .WillOnce(Invoke([](grpc::ClientContext*,
                          const v1::ListPriorContributorsRequest& request,
                          v1::ListPriorContributorsResponse* page) {
        EXPECT_TRUE(request.page_token().empty());
        page->add_user_ids("alice");
        page->add_user_ids("bob");
        page->set_next_page_token("bob");
        return grpc::Status::OK;
      }))
      .WillOnce(Invoke([](grpc::ClientContext*,
                          const v1::ListPriorContributorsRequest& request,
                          v1::ListPriorContributorsResponse* page) {
        EXPECT_EQ(request.page_token(), "bob");
        page->add_user_ids("carol");
        return grpc::Status::OK;
      }));
  absl::StatusOr<std::vector<std::string>> users = source_.PriorContributors();
  ASSERT_TRUE(users.ok()) << users.status();
  EXPECT_THAT(*users, ElementsAre("alice", "bob", "carol"));
}

}  // namespace
}  // namespace taaco
