// What hostile calls cost the services: time and resident memory, read
// from /proc. ctest label "resources": sanitizer runs leave these out
// (.ci/run), since under a sanitizer a process's memory is mostly shadow
// and quarantine and its time several times the service's.
#include <chrono>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/api/limits.h"
#include "google/protobuf/unknown_field_set.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::PeakResidentBytes;
using ::taaco::testing::Predict;
using ::taaco::testing::ResetPeakResident;
using ::taaco::testing::ResidentBytes;
using ::taaco::testing::SmallPredict;
using ::taaco::testing::SmallTask;
using ::taaco::testing::StartTestStack;
using ::taaco::testing::Submit;
using ::taaco::testing::TaacoStack;
using ::taaco::testing::TrainedUser;
using Service = TaacoStack::Service;

constexpr double kMiB = 1 << 20;

// The Predict of the report: one task whose objects list "knife" 12,000
// times (108 KB). Refused for the count at once; no memory taken.
TEST(ResourceBoundsTest, AHugePredictIsRefusedAtOnceAndCostsNoMemory) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  TrainedUser(clients, "robot-user");
  v1::PredictRequest huge = SmallPredict("robot-user");
  for (int i = 0; i < 12000; ++i) huge.mutable_task()->add_objects("knife");
  v1::PredictResponse response;
  ASSERT_TRUE(
      Predict(*clients.personalization, SmallPredict("robot-user"), &response)
          .ok());
  const int64_t before = ResidentBytes(stack->pid(Service::kPersonalization));
  const auto start = std::chrono::steady_clock::now();
  const grpc::Status status =
      Predict(*clients.personalization, huge, &response);
  const double millis = std::chrono::duration<double, std::milli>(
                            std::chrono::steady_clock::now() - start)
                            .count();
  const int64_t after = ResidentBytes(stack->pid(Service::kPersonalization));
  std::cout << "108 KB Predict (" << huge.ByteSizeLong()
            << " bytes): " << status.error_code() << " \""
            << status.error_message() << "\" in " << millis
            << " ms; personalization resident " << before / kMiB << " -> "
            << after / kMiB << " MiB\n";
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "task.objects: "))
      << status.error_message();
  // The round trip; the work is microseconds.
  EXPECT_LT(millis, 200);
  EXPECT_LT(after - before, 16 * kMiB);

  // Legal items, too many tokens for one prediction under the user's
  // vocabulary: refused too, naming the task. (The small vocabulary has 2
  // object concepts; 32 objects of it are within the token limit, so it
  // is the count of items that bounds this user.)
  v1::PredictRequest repeated = SmallPredict("robot-user");
  repeated.mutable_task()->add_objects("Knife ");
  EXPECT_EQ(Predict(*clients.personalization, repeated, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

// A request padded to 15 MB with fields its type does not have: a
// method's request is parsed with them, kept as unknown fields.
template <class Request>
Request PaddedTo15MB(Request request) {
  google::protobuf::UnknownFieldSet* unknown =
      request.GetReflection()->MutableUnknownFields(&request);
  // Three bytes each: a two-byte tag and a one-byte varint.
  for (int i = 0; i < (15 << 20) / 3; ++i) unknown->AddVarint(1000, 1);
  return request;
}

// Every service's methods that take no more than a Predict, a piece of
// feedback or a few ids have limits of that size: 15 MB sent to one of
// them (within the port's 16 MB) is refused for its size before it is
// parsed, in each service. Parsed, a Predict of two million objects, a
// submission of two million conditions or a request of five million
// unknown fields would take over 100 MB.
TEST(ResourceBoundsTest, RequestsBeyondTheirMethodsLimitAreRefusedUnparsed) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  TrainedUser(clients, "bulky-user");
  struct Case {
    const char* name;
    Service service;
    std::function<grpc::Status(grpc::ClientContext*)> call;
    size_t limit;
  };
  // 15 MB of repeated "knife", seven bytes each (a tag, a length, the text).
  constexpr int kKnives = (15 << 20) / 7;
  v1::PredictRequest predict = SmallPredict("bulky-user");
  for (int i = 0; i < kKnives; ++i) {
    predict.mutable_task()->add_objects("knife");
  }
  v1::SubmitFeedbackRequest submission =
      SmallTask("bulky-user", 1, v1::ADAPTATION_DO_LATER);
  for (int i = 0; i < kKnives; ++i) {
    submission.mutable_preferences(0)->add_conditions("knife");
  }
  v1::TrainRequest train;
  train.set_user_id("bulky-user");
  train = PaddedTo15MB(train);
  v1::ListAuditEventsRequest audit = PaddedTo15MB(v1::ListAuditEventsRequest());
  const Case cases[] = {
      {"Predict", Service::kPersonalization,
       [&](grpc::ClientContext* context) {
         v1::PredictResponse response;
         return clients.personalization->Predict(context, predict, &response);
       },
       limits::kPredictRequestBytes},
      {"SubmitFeedback", Service::kFeedback,
       [&](grpc::ClientContext* context) {
         v1::SubmitFeedbackResponse response;
         return clients.feedback->SubmitFeedback(context, submission,
                                                 &response);
       },
       limits::kFeedbackRequestBytes},
      {"Train", Service::kPersonalization,
       [&](grpc::ClientContext* context) {
         v1::TrainResponse response;
         return clients.personalization->Train(context, train, &response);
       },
       limits::kSmallRequestBytes},
      {"ListAuditEvents", Service::kScoring,
       [&](grpc::ClientContext* context) {
         v1::ListAuditEventsResponse response;
         return clients.scoring->ListAuditEvents(context, audit, &response);
       },
       limits::kSmallRequestBytes},
  };
  for (const Case& c : cases) {
    const pid_t pid = stack->pid(c.service);
    ResetPeakResident(pid);
    const int64_t before = PeakResidentBytes(pid);
    grpc::ClientContext context;
    context.set_deadline(testing::In(60));
    const grpc::Status status = c.call(&context);
    const int64_t peak = PeakResidentBytes(pid);
    std::cout << "15 MB " << c.name << ": " << status.error_code() << " \""
              << status.error_message() << "\"; peak resident " << before / kMiB
              << " -> " << peak / kMiB << " MiB\n";
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << c.name;
    EXPECT_TRUE(
        absl::StrContains(status.error_message(),
                          absl::StrCat(c.name, " takes at most ", c.limit)))
        << status.error_message();
    // The bytes received, not the objects they would have made.
    EXPECT_LT(peak - before, 40 * kMiB) << c.name;
  }
  // The same methods answer legal requests as before.
  v1::PredictResponse answered;
  EXPECT_TRUE(
      Predict(*clients.personalization, SmallPredict("bulky-user"), &answered)
          .ok());
  v1::SubmitFeedbackResponse submitted;
  EXPECT_TRUE(Submit(*clients.feedback,
                     SmallTask("bulky-user", 2, v1::ADAPTATION_DO_LATER),
                     &submitted)
                  .ok());
  grpc::ClientContext context;
  v1::TrainRequest legal_train;
  legal_train.set_user_id("bulky-user");
  v1::TrainResponse trained;
  EXPECT_TRUE(
      clients.personalization->Train(&context, legal_train, &trained).ok());
}

// 100,000 GetVocabulary calls and 100,000 Predicts for random user ids,
// 20,000 rejected submissions: the services stay within a fixed memory.
TEST(ResourceBoundsTest, RandomUserIdsCannotGrowTheServices) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  auto in_parallel = [](int calls, const std::function<void(int)>& call) {
    constexpr int kThreads = 8;
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (int i = t; i < calls; i += kThreads) call(i);
      });
    }
    for (std::thread& thread : threads) thread.join();
  };
  std::mt19937_64 seed(11);
  const uint64_t salt = seed();
  auto random_user = [salt](int i) {
    return absl::StrCat("user-", salt ^ (uint64_t{2654435761u} * i));
  };
  // Warm up: the first calls allocate gRPC's buffers.
  in_parallel(2000, [&](int i) {
    grpc::ClientContext context;
    v1::GetVocabularyRequest request;
    request.set_user_id(random_user(-i - 1));
    v1::Vocabulary vocabulary;
    clients.feedback->GetVocabulary(&context, request, &vocabulary);
  });
  const pid_t feedback = stack->pid(Service::kFeedback);
  const pid_t personalization = stack->pid(Service::kPersonalization);
  const int64_t feedback_before = ResidentBytes(feedback);
  const int64_t personalization_before = ResidentBytes(personalization);
  in_parallel(100000, [&](int i) {
    grpc::ClientContext context;
    v1::GetVocabularyRequest request;
    request.set_user_id(random_user(i));
    v1::Vocabulary vocabulary;
    const grpc::Status status =
        clients.feedback->GetVocabulary(&context, request, &vocabulary);
    ASSERT_TRUE(status.ok()) << status.error_message();
  });
  in_parallel(20000, [&](int i) {
    v1::SubmitFeedbackRequest request =
        SmallTask(random_user(i), i, v1::ADAPTATION_DO_NOW);
    request.mutable_task()->clear_locations();  // rejected
    v1::SubmitFeedbackResponse response;
    ASSERT_EQ(Submit(*clients.feedback, request, &response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  });
  in_parallel(100000, [&](int i) {
    v1::PredictResponse response;
    ASSERT_EQ(Predict(*clients.personalization, SmallPredict(random_user(i)),
                      &response)
                  .error_code(),
              grpc::StatusCode::FAILED_PRECONDITION);
  });
  const int64_t feedback_after = ResidentBytes(feedback);
  const int64_t personalization_after = ResidentBytes(personalization);
  std::cout << "feedback-ingest " << feedback_before / kMiB << " -> "
            << feedback_after / kMiB << " MiB; personalization "
            << personalization_before / kMiB << " -> "
            << personalization_after / kMiB << " MiB\n";
  EXPECT_LT(feedback_after - feedback_before, 24 * kMiB);
  EXPECT_LT(personalization_after - personalization_before, 24 * kMiB);
}

// Resident memory within `limit` of `before` within a few seconds (the
// service hands freed memory back periodically).
int64_t SettledResidentBytes(pid_t pid, int64_t before, double limit) {
  int64_t now = ResidentBytes(pid);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(8);
  while (now - before >= limit && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    now = ResidentBytes(pid);
  }
  return now;
}

// An authenticated caller's 100 MB Predict (refused for its size) and a
// feedback import nested a million lists deep (refused for its depth):
// neither leaves its size behind in the service.
TEST(ResourceBoundsTest, RefusedHugeRequestsLeaveNoMemoryBehind) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(/*import_scores=*/false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  TrainedUser(clients, "memory-user");
  const pid_t personalization = stack->pid(Service::kPersonalization);
  const pid_t feedback = stack->pid(Service::kFeedback);
  v1::PredictResponse response;
  ASSERT_TRUE(
      Predict(*clients.personalization, SmallPredict("memory-user"), &response)
          .ok());
  const int64_t personalization_before = ResidentBytes(personalization);
  v1::PredictRequest huge = SmallPredict("memory-user");
  huge.mutable_task()->set_action(std::string(100 << 20, 'a'));
  const grpc::Status refused =
      Predict(*clients.personalization, huge, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << refused.error_message();
  const int64_t personalization_after =
      SettledResidentBytes(personalization, personalization_before, 20 * kMiB);

  const int64_t feedback_before = ResidentBytes(feedback);
  v1::ImportPersonaRequest deep = testing::SmallVocabularyImport("memory-user");
  deep.set_preferences_jsonl(std::string(1000000, '[') +
                             std::string(1000000, ']') + "\n");
  grpc::ClientContext context;
  context.set_deadline(testing::In(60));
  v1::ImportPersonaResponse imported;
  const grpc::Status too_deep =
      clients.feedback->ImportPersona(&context, deep, &imported);
  EXPECT_EQ(too_deep.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StrContains(too_deep.error_message(), "preferences_jsonl"))
      << too_deep.error_message();
  EXPECT_TRUE(absl::StrContains(too_deep.error_message(), "nested deeper"))
      << too_deep.error_message();
  const int64_t feedback_after =
      SettledResidentBytes(feedback, feedback_before, 20 * kMiB);
  std::cout << "100 MB Predict: personalization "
            << personalization_before / kMiB << " -> "
            << personalization_after / kMiB
            << " MiB; million-deep import: feedback-ingest "
            << feedback_before / kMiB << " -> " << feedback_after / kMiB
            << " MiB\n";
  EXPECT_LT(personalization_after - personalization_before, 20 * kMiB);
  EXPECT_LT(feedback_after - feedback_before, 20 * kMiB);
}

}  // namespace
}  // namespace taaco
