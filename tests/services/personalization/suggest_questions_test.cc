// SuggestQuestions on the real personalization service (in this process,
// with a user trained from two pieces of feedback): questions agree with
// what Predict answers in their situation, come most uncertain first, are
// the same on every call, and the limits name their field.
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/stack/in_process_services.h"

namespace taaco {
namespace {

using testing::InProcessServices;

v1::Task Candidate(const std::string& action, const std::string& object) {
  v1::Task task;
  task.set_action(action);
  task.set_activity("tidying up");
  task.add_objects(object);
  task.add_locations("kitchen");
  return task;
}

v1::SuggestQuestionsRequest Request() {
  v1::SuggestQuestionsRequest request;
  request.set_user_id(InProcessServices::kUser);
  *request.add_candidates() = Candidate("handling thing 0", "knife");
  *request.add_candidates() = Candidate("handling thing 1", "glass");
  *request.add_candidates() = Candidate("polishing the silver", "knife");
  *request.add_candidates() = Candidate("stacking the plates", "glass");
  request.set_k(3);
  return request;
}

grpc::Status Suggest(InProcessServices& services,
                     const v1::SuggestQuestionsRequest& request,
                     v1::SuggestQuestionsResponse* response) {
  grpc::ClientContext context;
  return services.personalization().SuggestQuestions(&context, request,
                                                     response);
}

TEST(SuggestQuestionsTest, QuestionsAgreeWithPredictAndComeMostUncertainFirst) {
  InProcessServices services;
  v1::SuggestQuestionsResponse first;
  const grpc::Status status = Suggest(services, Request(), &first);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(first.questions_size(), 3);
  EXPECT_EQ(first.model_source(), v1::MODEL_SOURCE_USER);
  EXPECT_GT(first.model_version(), 0);
  for (int i = 0; i < first.questions_size(); ++i) {
    const v1::Question& question = first.questions(i);
    if (i > 0) {
      EXPECT_LE(question.uncertainty(), first.questions(i - 1).uncertainty());
    }
    EXPECT_TRUE(absl::StartsWith(question.reason(), "unsure between "))
        << question.reason();
    // Every state variable named, at most one true.
    ASSERT_EQ(question.state().variables_size(), 2);
    int true_count = 0;
    for (const v1::StateVariable& variable : question.state().variables()) {
      true_count += variable.value() ? 1 : 0;
    }
    EXPECT_LE(true_count, 1);
    // Predict in the question's situation answers what the question says.
    v1::PredictRequest predict;
    predict.set_user_id(InProcessServices::kUser);
    *predict.mutable_task() = question.task();
    *predict.mutable_state() = question.state();
    v1::PredictResponse answer;
    grpc::ClientContext context;
    ASSERT_TRUE(
        services.personalization().Predict(&context, predict, &answer).ok());
    ASSERT_EQ(question.unsure_between_size(), 2);
    EXPECT_EQ(answer.adaptation(), question.unsure_between(0).adaptation());
    for (const v1::AdaptationProbability& p : answer.probabilities()) {
      if (p.adaptation() == question.unsure_between(0).adaptation()) {
        EXPECT_NEAR(p.probability(), question.unsure_between(0).probability(),
                    1e-6);
      }
      if (p.adaptation() == question.unsure_between(1).adaptation()) {
        EXPECT_NEAR(p.probability(), question.unsure_between(1).probability(),
                    1e-6);
      }
    }
    EXPECT_NEAR(question.uncertainty(),
                1 - (question.unsure_between(0).probability() -
                     question.unsure_between(1).probability()),
                1e-9);
  }
  // The same on every call.
  v1::SuggestQuestionsResponse again;
  ASSERT_TRUE(Suggest(services, Request(), &again).ok());
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(first, again));
}

TEST(SuggestQuestionsTest, LimitsNameTheirField) {
  InProcessServices services;
  auto refused = [&](const v1::SuggestQuestionsRequest& request) {
    v1::SuggestQuestionsResponse response;
    const grpc::Status status = Suggest(services, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(response.questions_size(), 0);
    return status.error_message();
  };
  v1::SuggestQuestionsRequest many = Request();
  while (many.candidates_size() <= 256) {
    *many.add_candidates() =
        Candidate(absl::StrCat("task ", many.candidates_size()), "glass");
  }
  EXPECT_TRUE(absl::StartsWith(refused(many), "candidates: at most 256"));
  v1::SuggestQuestionsRequest none = Request();
  none.clear_candidates();
  EXPECT_TRUE(absl::StartsWith(refused(none), "candidates: "));
  v1::SuggestQuestionsRequest greedy = Request();
  greedy.set_k(33);
  EXPECT_TRUE(absl::StartsWith(refused(greedy), "k: "));
  v1::SuggestQuestionsRequest empty_action = Request();
  empty_action.mutable_candidates(1)->clear_action();
  EXPECT_TRUE(absl::StartsWith(refused(empty_action), "candidates[1].action"))
      << refused(empty_action);
}

}  // namespace
}  // namespace taaco
