// A person who withdraws is forgotten: after DeleteUser nothing of theirs
// (feedback, vocabulary, model, the robot's recorded decisions) is left in
// any service's SQLite files (read byte by byte, the write-ahead
// logs too), nor in memory (Predict and GetModelInfo know no model), and
// the files were never readable by anyone but the service's own account.
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;

// Texts nobody else uses, so that finding them anywhere means the user's.
constexpr char kUser[] = "withdrawn-zq7731";
constexpr char kAction[] = "winding the zq7731 heirloom clock";
constexpr char kConcept[] = "belonged to zq7731's grandmother";

std::string ReadAll(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::stringstream bytes;
  bytes << file.rdbuf();
  return bytes.str();
}

// The database file and whatever SQLite keeps beside it.
std::vector<std::string> DatabaseFiles(const std::string& root,
                                       Service service) {
  const std::string db = TaacoStack::DatabasePath(root, service);
  std::vector<std::string> files;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    if (std::filesystem::exists(db + suffix)) files.push_back(db + suffix);
  }
  return files;
}

TEST(UserDeletionTest, NothingOfTheUserRemainsOnDiskOrInMemory) {
  const std::string root = ::testing::TempDir() + "/user-deletion";
  std::filesystem::remove_all(root);
  std::unique_ptr<TaacoStack> stack =
      testing::StartTestStack(/*import_scores=*/false, {}, {}, {}, root);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  testing::GiveSmallVocabulary(*clients.feedback, kUser);
  {
    grpc::ClientContext context;
    v1::AddConceptRequest request;
    request.set_user_id(kUser);
    request.mutable_definition()->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    request.mutable_definition()->set_concept_text(kConcept);
    v1::Vocabulary vocabulary;
    ASSERT_TRUE(
        clients.feedback->AddConcept(&context, request, &vocabulary).ok());
  }
  // The persona's one task and these.
  constexpr int kFeedback = 6;
  for (int i = 0; i < kFeedback; ++i) {
    v1::SubmitFeedbackRequest request = testing::SmallTask(
        kUser, i, i % 2 ? v1::ADAPTATION_NO_ACTION : v1::ADAPTATION_DO_NOW);
    request.mutable_task()->set_action(absl::StrCat(kAction, " ", i));
    request.mutable_preferences(0)->mutable_explanations(0)->set_concept_text(
        kConcept);
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(testing::Submit(*clients.feedback, request, &response).ok());
  }
  absl::StatusOr<v1::ModelInfo> model =
      testing::WaitForModel(*clients.personalization, kUser, kFeedback + 1);
  ASSERT_TRUE(model.ok()) << model.status();

  // The robot asked about one of their tasks: a decision is journaled.
  {
    grpc::ClientContext predict_context;
    v1::PredictRequest predict;
    predict.set_user_id(kUser);
    *predict.mutable_task() =
        testing::SmallTask(kUser, 0, v1::ADAPTATION_DO_NOW).task();
    predict.mutable_task()->set_action(absl::StrCat(kAction, " 0"));
    v1::PredictResponse answer;
    ASSERT_TRUE(
        clients.personalization->Predict(&predict_context, predict, &answer)
            .ok());
    ASSERT_FALSE(answer.decision_id().empty());
  }

  // Before: the user is in the files, which only their owner may read.
  const std::string feedback_bytes = [&] {
    std::string all;
    for (const std::string& file : DatabaseFiles(root, Service::kFeedback))
      all += ReadAll(file);
    return all;
  }();
  ASSERT_NE(feedback_bytes.find(kUser), std::string::npos);
  ASSERT_NE(feedback_bytes.find(kAction), std::string::npos);
  // The journal is written within milliseconds of the answer.
  std::string personalization_bytes;
  for (int attempt = 0; attempt < 100; ++attempt) {
    personalization_bytes.clear();
    for (const std::string& file :
         DatabaseFiles(root, Service::kPersonalization)) {
      personalization_bytes += ReadAll(file);
    }
    if (personalization_bytes.find(kAction) != std::string::npos) break;
    absl::SleepFor(absl::Milliseconds(50));
  }
  ASSERT_NE(personalization_bytes.find(kAction), std::string::npos);
  for (Service service :
       {Service::kScoring, Service::kPersonalization, Service::kFeedback}) {
    for (const std::string& file : DatabaseFiles(root, service)) {
      struct stat status;
      ASSERT_EQ(::stat(file.c_str(), &status), 0) << file;
      EXPECT_EQ(status.st_mode & 0777, 0600) << file;
    }
  }

  grpc::ClientContext context;
  v1::DeleteUserRequest request;
  request.set_user_id(kUser);
  v1::DeleteUserResponse deleted;
  const grpc::Status status =
      clients.feedback->DeleteUser(&context, request, &deleted);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(deleted.feedback_deleted(), kFeedback + 1);
  EXPECT_TRUE(deleted.model_deleted());
  EXPECT_EQ(deleted.decisions_deleted(), 1);

  // In memory: no model, no feedback, no vocabulary.
  {
    grpc::ClientContext predict_context;
    v1::PredictRequest predict;
    predict.set_user_id(kUser);
    *predict.mutable_task() =
        testing::SmallTask(kUser, 0, v1::ADAPTATION_DO_NOW).task();
    v1::PredictResponse answer;
    EXPECT_FALSE(
        clients.personalization->Predict(&predict_context, predict, &answer)
            .ok());
    grpc::ClientContext info_context;
    v1::GetModelInfoRequest info_request;
    info_request.set_user_id(kUser);
    v1::ModelInfo info;
    const grpc::Status info_status = clients.personalization->GetModelInfo(
        &info_context, info_request, &info);
    EXPECT_TRUE(!info_status.ok() || info.model_version() == 0)
        << info.ShortDebugString();
    EXPECT_FALSE(info.has_vocabulary()) << info.ShortDebugString();
    grpc::ClientContext list_context;
    v1::ListFeedbackRequest list;
    list.set_user_id(kUser);
    v1::ListFeedbackResponse listed;
    ASSERT_TRUE(
        clients.feedback->ListFeedback(&list_context, list, &listed).ok());
    EXPECT_EQ(listed.feedback_size(), 0);
  }

  // On disk, while the services run (what a copied disk would show): the
  // user's id in none of the three services' files, their texts in
  // neither feedback-ingest's nor personalization's. (concept-scoring's
  // shared cache may keep ratings of the texts as components, never who
  // they came from.)
  for (Service service :
       {Service::kScoring, Service::kPersonalization, Service::kFeedback}) {
    for (const std::string& file : DatabaseFiles(root, service)) {
      const std::string bytes = ReadAll(file);
      EXPECT_EQ(bytes.find(kUser), std::string::npos) << file;
      if (service == Service::kScoring) continue;
      EXPECT_EQ(bytes.find(kAction), std::string::npos) << file;
      EXPECT_EQ(bytes.find(kConcept), std::string::npos) << file;
    }
  }
}

}  // namespace
}  // namespace taaco
