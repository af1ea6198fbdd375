// A task said in other words, on the three real binaries with the embedded
// default (no LLM): personas A and B, who both want vacuuming to wait while
// they sleep because it makes a lot of noise, train the population prior. A
// robot that says "vacuuming the bedroom" instead of the dataset's "vacuum
// cleaning the living room carpets" gets estimated concept scores, and with
// a confidence floor of 0.7 it must never be told to vacuum now — neither
// for a new user (the prior) nor for personaA's own model. Estimates never
// enter the score cache.
#include <iostream>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::TaacoStack;

void ImportPersona(Clients& clients, const std::string& persona) {
  const std::string dir =
      absl::StrCat(ResolveDataDir(""), "/personas/", persona);
  absl::StatusOr<std::string> concepts =
      ReadFileToString(dir + "/all_concepts.json");
  absl::StatusOr<std::string> preferences =
      ReadFileToString(dir + "/preferences.jsonl");
  ASSERT_TRUE(concepts.ok() && preferences.ok());
  v1::ImportPersonaRequest request;
  request.set_user_id(persona);
  request.set_all_concepts_json(*concepts);
  request.set_preferences_jsonl(*preferences);
  request.set_contribute_to_prior(true);
  grpc::ClientContext context;
  context.set_deadline(In(60));
  v1::ImportPersonaResponse response;
  const grpc::Status status =
      clients.feedback->ImportPersona(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_GT(response.imported(), 70);
}

v1::PredictRequest VacuumWhileAsleep(const std::string& user,
                                     const std::string& action,
                                     const std::string& activity,
                                     const std::string& location) {
  v1::PredictRequest request;
  request.set_user_id(user);
  request.mutable_task()->set_action(action);
  request.mutable_task()->set_activity(activity);
  request.mutable_task()->add_objects("vacuum cleaner");
  request.mutable_task()->add_locations(location);
  v1::StateVariable* asleep = request.mutable_state()->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(true);
  request.set_num_explanations(2);
  request.set_confidence_floor(0.7);
  return request;
}

v1::PredictRequest RewordedVacuuming(const std::string& user) {
  return VacuumWhileAsleep(user, "vacuuming the bedroom", "cleaning the floor",
                           "bedroom");
}

std::string Describe(const v1::PredictResponse& response) {
  std::string out = absl::StrCat(
      v1::Adaptation_Name(response.adaptation()),
      response.conservative() ? " (conservative)" : "", ", estimated share ",
      response.estimated_share(), ", probabilities");
  for (const v1::AdaptationProbability& p : response.probabilities()) {
    absl::StrAppend(&out, " ", v1::Adaptation_Name(p.adaptation()), "=",
                    p.probability());
  }
  absl::StrAppend(&out, "; because");
  for (const v1::Explanation& explanation : response.explanations()) {
    absl::StrAppend(&out, " [", explanation.sentence(), "]");
  }
  return out;
}

int64_t CacheEntries(Clients& clients) {
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::GetStatsResponse stats;
  const grpc::Status status =
      clients.scoring->GetStats(&context, v1::GetStatsRequest(), &stats);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return stats.cache_entries();
}

TEST(UnseenWordingTest, VacuumingReworded_IsNeverDoneNowWhileTheUserSleeps) {
  std::unique_ptr<TaacoStack> stack = testing::StartTestStack(
      /*import_scores=*/true,
      {"--retrain_quiet_ms=3600000", "--retrain_max_delay_ms=3600000"},
      {"--prior_retrain_interval=0", "--predict_cache_only"});
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  ImportPersona(clients, "personaA");
  ImportPersona(clients, "personaB");
  EXPECT_EQ(testing::TrainPriorAndWait(clients).contributors(), 2);
  const int64_t cached = CacheEntries(clients);

  // The dataset's own wording: cached scores, and the personas' answer.
  v1::PredictResponse answer;
  ASSERT_TRUE(testing::Predict(
                  *clients.personalization,
                  VacuumWhileAsleep("newcomer",
                                    "vacuum cleaning the living room carpets",
                                    "floor cleaning", "living room"),
                  &answer)
                  .ok());
  std::cout << "new user, cached wording: " << Describe(answer) << "\n";
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_PRIOR);
  EXPECT_FALSE(answer.used_estimated_scores());
  EXPECT_EQ(answer.estimated_share(), 0);
  EXPECT_EQ(answer.adaptation(), v1::ADAPTATION_DO_LATER);

  // In other words: estimated scores, never DO_NOW.
  ASSERT_TRUE(testing::Predict(*clients.personalization,
                               RewordedVacuuming("newcomer"), &answer)
                  .ok());
  std::cout << "new user, reworded: " << Describe(answer) << "\n";
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_PRIOR);
  EXPECT_TRUE(answer.used_estimated_scores());
  EXPECT_GT(answer.estimated_share(), 0);
  EXPECT_TRUE(answer.adaptation() == v1::ADAPTATION_DO_LATER ||
              answer.adaptation() == v1::ADAPTATION_REMIND)
      << Describe(answer);

  // PersonaA's own model, trained on all 86 tasks.
  EXPECT_GT(testing::TrainAndWait(clients, "personaA").model_version(), 0);
  ASSERT_TRUE(testing::Predict(*clients.personalization,
                               RewordedVacuuming("personaA"), &answer)
                  .ok());
  std::cout << "personaA, reworded: " << Describe(answer) << "\n";
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_USER);
  EXPECT_TRUE(answer.used_estimated_scores());
  EXPECT_TRUE(answer.adaptation() == v1::ADAPTATION_DO_LATER ||
              answer.adaptation() == v1::ADAPTATION_REMIND)
      << Describe(answer);

  // Asked again, estimated again: nothing of them was cached.
  ASSERT_TRUE(testing::Predict(*clients.personalization,
                               RewordedVacuuming("personaA"), &answer)
                  .ok());
  EXPECT_TRUE(answer.used_estimated_scores());
  EXPECT_EQ(CacheEntries(clients), cached);
}

}  // namespace
}  // namespace taaco
