// The caregiver app's JSON API over the real services (in this process):
// JSON in protobuf's mapping both ways, and the services' own field-naming
// errors passed through.
#include "services/caregiver_web/caregiver_api.h"

#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/stack/in_process_services.h"

namespace taaco {
namespace {

constexpr char kToken[] = "header.claims.signature";

// The API over the real services: JSON in protobuf's mapping both ways, and
// the services' own field-naming errors passed through.
TEST(CaregiverApiTest, ForwardsToTheServicesInProtobufsJsonMapping) {
  testing::InProcessServices services;
  const CaregiverApi api(services.personalization_channel(),
                         services.feedback_channel());
  const CaregiverApi::Reply info =
      api.Handle("Personalization/GetModelInfo", kToken,
                 absl::StrCat("{\"userId\": \"",
                              testing::InProcessServices::kUser, "\"}"));
  ASSERT_EQ(info.http_status, 200) << info.json;
  const nlohmann::json model = nlohmann::json::parse(info.json);
  EXPECT_EQ(model["userId"], testing::InProcessServices::kUser);
  EXPECT_EQ(model["modelVersion"], "1");  // int64 as a string, as mapped
  EXPECT_TRUE(model.contains("trainingInProgress"));  // defaults printed

  const CaregiverApi::Reply answer = api.Handle(
      "Personalization/Predict", kToken,
      absl::StrCat(R"({"userId": ")", testing::InProcessServices::kUser,
                   R"(", "task": {"action": "handling thing 0",
                   "activity": "tidying up", "objects": ["knife"],
                   "locations": ["kitchen"]}, "numExplanations": 2})"));
  ASSERT_EQ(answer.http_status, 200) << answer.json;
  const nlohmann::json predicted = nlohmann::json::parse(answer.json);
  EXPECT_TRUE(absl::StartsWith(predicted["adaptation"].get<std::string>(),
                               "ADAPTATION_"));
  EXPECT_EQ(predicted["probabilities"].size(), 4u);

  const CaregiverApi::Reply refused = api.Handle(
      "FeedbackIngest/SubmitFeedback", kToken,
      absl::StrCat(R"({"userId": ")", testing::InProcessServices::kUser,
                   R"(", "clientRequestId": "web-1", "task": {"action": "a",
                   "activity": "b", "objects": ["cup", "Cup"]},
                   "preferences": [{"adaptation": "ADAPTATION_DO_NOW"}]})"));
  EXPECT_EQ(refused.http_status, 400);
  const nlohmann::json error = nlohmann::json::parse(refused.json)["error"];
  EXPECT_EQ(error["code"], "INVALID_ARGUMENT");
  EXPECT_EQ(error["field"], "task.objects[1]");
}

}  // namespace
}  // namespace taaco
