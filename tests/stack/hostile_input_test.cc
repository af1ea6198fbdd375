// The three service binaries against hostile callers and failing storage:
// requests over the limits are refused at once and cost no memory, random
// user ids cannot grow the services, long histories stay readable, a
// killed trainer still ends with the latest model, corrupt records and
// blobs are named and reported, a full disk loses nothing acknowledged,
// and a deleted user's model never comes back.
#include <sqlite3.h>
#include <sys/mount.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/limits.h"
#include "common/core/model/model_snapshot.h"
#include "common/testing/fake_llm_server.h"
#include "common/testing/scratch_directory.h"
#include "common/testing/service_process.h"
#include "common/testing/taaco_stack.h"
#include "common/util/data_dir.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "services/personalization/model_store.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::GiveSmallVocabulary;
using ::taaco::testing::Health;
using ::taaco::testing::In;
using ::taaco::testing::Predict;
using ::taaco::testing::SmallPredict;
using ::taaco::testing::SmallTask;
using ::taaco::testing::StackChannel;
using ::taaco::testing::StartTestStack;
using ::taaco::testing::Submit;
using ::taaco::testing::TaacoStack;
using ::taaco::testing::TrainedUser;
using ::taaco::testing::WaitForModel;
using Service = TaacoStack::Service;

constexpr double kMiB = 1 << 20;

// A folder for a stack's SQLite files that the test can open itself.
using TempRoot = testing::ScratchDirectory;

// Runs one SQL statement on a service's file (while it is stopped).
void ExecuteSql(const std::string& db, const std::string& sql) {
  sqlite3* handle = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &handle), SQLITE_OK);
  char* error = nullptr;
  EXPECT_EQ(sqlite3_exec(handle, sql.c_str(), nullptr, nullptr, &error),
            SQLITE_OK)
      << (error != nullptr ? error : "");
  sqlite3_free(error);
  sqlite3_close(handle);
}

int64_t CountRows(const std::string& db, const std::string& sql) {
  sqlite3* handle = nullptr;
  if (sqlite3_open_v2(db.c_str(), &handle, SQLITE_OPEN_READONLY, nullptr) !=
      SQLITE_OK) {
    return -1;
  }
  sqlite3_stmt* statement = nullptr;
  int64_t count = -1;
  if (sqlite3_prepare_v2(handle, sql.c_str(), -1, &statement, nullptr) ==
          SQLITE_OK &&
      sqlite3_step(statement) == SQLITE_ROW) {
    count = sqlite3_column_int64(statement, 0);
  }
  sqlite3_finalize(statement);
  sqlite3_close(handle);
  return count;
}

TEST(HostileInputTest, FeedbackAndVocabulariesStayWithinTheirLimits) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "limits");
  auto expect_invalid = [](const grpc::Status& status,
                           const std::string& field) {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << field << ": " << status.error_message();
    EXPECT_TRUE(absl::StartsWith(status.error_message(), field + ": "))
        << status.error_message();
  };
  v1::SubmitFeedbackResponse response;
  {
    v1::SubmitFeedbackRequest request =
        SmallTask("limits", 1, v1::ADAPTATION_DO_LATER);
    request.mutable_preferences(0)->add_conditions("user is asleep");
    request.mutable_preferences(0)->add_conditions("user is asleep");
    expect_invalid(Submit(*clients.feedback, request, &response),
                   "preferences[0].conditions[1]");
  }
  {
    v1::SubmitFeedbackRequest request =
        SmallTask("limits", 2, v1::ADAPTATION_DO_NOW);
    for (int i = 0; i <= limits::kNewConceptsPerRequest; ++i) {
      v1::ConceptDefinition* definition = request.add_new_concepts();
      definition->set_component_type(v1::COMPONENT_TYPE_OBJECT);
      definition->set_concept_text(absl::StrCat("new concept ", i));
    }
    expect_invalid(Submit(*clients.feedback, request, &response),
                   "new_concepts");
  }
  {
    // A vocabulary over the limit is not imported.
    std::string concepts = R"({"input": {"action": [)";
    for (int i = 0; i <= limits::kConceptsPerVocabulary; ++i) {
      absl::StrAppend(&concepts, i == 0 ? "" : ", ", "\"concept ", i, "\"");
    }
    absl::StrAppend(&concepts,
                    R"(], "activity": [], "object": [], "location": []},)"
                    R"( "context": ["weekend"], "output": []})");
    v1::ImportPersonaRequest request;
    request.set_user_id("limits");
    request.set_all_concepts_json(concepts);
    request.set_preferences_jsonl(
        R"({"action": "a", "activity": "b", "object": ["c"], "location": ["d"],)"
        R"( "preferences": [{"action": "do now", "conditions": [],)"
        R"( "explanations": [], "explanations_opposing": []}]})");
    grpc::ClientContext context;
    v1::ImportPersonaResponse imported;
    expect_invalid(
        clients.feedback->ImportPersona(&context, request, &imported),
        "all_concepts_json");
  }
  {
    // One concept at a time, up to the limit and not beyond.
    v1::AddConceptRequest request;
    request.set_user_id("limits");
    request.mutable_definition()->set_component_type(v1::COMPONENT_TYPE_ACTION);
    grpc::Status status;
    int added = 0;
    for (int i = 0; i <= limits::kConceptsPerVocabulary; ++i) {
      request.mutable_definition()->set_concept_text(
          absl::StrCat("concept ", i));
      grpc::ClientContext context;
      v1::Vocabulary vocabulary;
      status = clients.feedback->AddConcept(&context, request, &vocabulary);
      if (!status.ok()) break;
      ++added;
    }
    expect_invalid(status, "definition");
    EXPECT_EQ(added, limits::kConceptsPerVocabulary - 6);  // 6 to begin with
  }
  {
    grpc::ClientContext context;
    v1::ListFeedbackRequest request;
    request.set_user_id("limits");
    request.set_page_size(limits::kFeedbackPageSize + 1);
    v1::ListFeedbackResponse listed;
    expect_invalid(clients.feedback->ListFeedback(&context, request, &listed),
                   "page_size");
  }
}

// Twenty records of about 240 KB each (within the per-record limit) make
// a history larger than one page may be: ListFeedback pages by bytes, and
// the trainer reads them all.
TEST(HostileInputTest, LongFeedbackHistoriesStayReadableAndTrainable) {
  // One epoch of a one-layer network: what matters is that every record is
  // read and trained on (with 32 objects and 32 locations a task, an epoch
  // of the shipped network takes most of a minute under the sanitizers).
  std::unique_ptr<TaacoStack> stack = StartTestStack(
      false, {}, {"--config_overrides=max_epochs=1 layers=1 ff_width=16"});
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  GiveSmallVocabulary(*clients.feedback, "long");
  constexpr int kRecords = 20;
  for (int r = 0; r < kRecords; ++r) {
    v1::SubmitFeedbackRequest request;
    request.set_user_id("long");
    request.set_client_request_id(absl::StrCat("long-", r));
    v1::Task* task = request.mutable_task();
    task->set_action(absl::StrCat("moving box ", r));
    task->set_activity("tidying up");
    for (int i = 0; i < limits::kItemsPerComponentType; ++i) {
      task->add_objects(absl::StrCat("object ", i, " ", std::string(990, 'o')));
      task->add_locations(
          absl::StrCat("place ", i, " ", std::string(990, 'p')));
    }
    for (const char* condition : {"user is asleep", "guests are present", ""}) {
      v1::Preference* level = request.add_preferences();
      level->set_adaptation(*condition ? v1::ADAPTATION_DO_LATER
                                       : v1::ADAPTATION_DO_NOW);
      if (*condition) level->add_conditions(condition);
      for (int i = 0; i < 29; ++i) {
        for (const char* concept_text : {"is sharp", "is fragile"}) {
          v1::ConceptRef* why = level->add_explanations();
          why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
          why->set_component(task->objects(i));
          why->set_concept_text(concept_text);
        }
      }
    }
    ASSERT_LT(request.ByteSizeLong(), limits::kFeedbackBytes);
    ASSERT_GT(request.ByteSizeLong(), 200000u);
    v1::SubmitFeedbackResponse response;
    const grpc::Status status = Submit(*clients.feedback, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  int pages = 0, records = 0;
  std::string token;
  do {
    grpc::ClientContext context;
    v1::ListFeedbackRequest request;
    request.set_user_id("long");
    request.set_page_size(limits::kFeedbackPageSize);
    request.set_page_token(token);
    v1::ListFeedbackResponse page;
    ASSERT_TRUE(clients.feedback->ListFeedback(&context, request, &page).ok());
    EXPECT_LE(page.ByteSizeLong(), limits::kFeedbackPageBytes + (300 << 10));
    records += page.feedback_size();
    token = page.next_page_token();
    ++pages;
  } while (!token.empty());
  EXPECT_EQ(records, kRecords + 1);
  EXPECT_GE(pages, 2);
  const absl::StatusOr<v1::ModelInfo> info =
      WaitForModel(*clients.personalization, "long", kRecords + 1, 300);
  EXPECT_TRUE(info.ok()) << info.status();
}

// personalization is killed while it trains the user (after accepting the
// retrain): once it is back, the model still comes to cover every record.
TEST(HostileInputTest, AKilledTrainerStillEndsWithTheLatestModel) {
  std::unique_ptr<TaacoStack> stack = StartTestStack(false);
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  TrainedUser(clients, "durable");
  constexpr int kTasks = 6;
  for (int i = 0; i < kTasks; ++i) {
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(Submit(*clients.feedback,
                       SmallTask("durable", i, v1::ADAPTATION_REMIND),
                       &response)
                    .ok());
  }
  // Wait for the retrain to be under way, then kill -9.
  const absl::Time deadline = absl::Now() + absl::Seconds(30);
  bool training = false;
  while (!training && absl::Now() < deadline) {
    grpc::ClientContext context;
    v1::GetModelInfoRequest request;
    request.set_user_id("durable");
    v1::ModelInfo info;
    training =
        clients.personalization->GetModelInfo(&context, request, &info).ok() &&
        info.training_in_progress();
    if (!training) absl::SleepFor(absl::Milliseconds(5));
  }
  ASSERT_TRUE(training);
  stack->Kill(Service::kPersonalization);
  absl::SleepFor(absl::Seconds(1));
  ASSERT_TRUE(stack->Restart(Service::kPersonalization).ok());
  Clients after_restart(*stack);
  const absl::StatusOr<v1::ModelInfo> info =
      WaitForModel(*after_restart.personalization, "durable", kTasks + 1);
  EXPECT_TRUE(info.ok()) << info.status();
}

// A record whose bytes were damaged on disk: named (never its contents) in
// the error, reported by health, and the user's model keeps serving while
// the failed retrain shows in GetModelInfo.
TEST(HostileInputTest, ACorruptRecordIsNamedReportedAndDoesNotStopTheModel) {
  TempRoot root;
  std::unique_ptr<TaacoStack> stack =
      StartTestStack(false, {}, {}, {}, root.path());
  ASSERT_NE(stack, nullptr);
  {
    Clients clients(*stack);
    TrainedUser(clients, "damaged");
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(Submit(*clients.feedback,
                       SmallTask("damaged", 1, v1::ADAPTATION_DO_NOW),
                       &response)
                    .ok());
    ASSERT_TRUE(WaitForModel(*clients.personalization, "damaged", 2).ok());
  }
  ASSERT_EQ(stack->Stop(Service::kFeedback), 0);
  ExecuteSql(TaacoStack::DatabasePath(root.path(), Service::kFeedback),
             "UPDATE feedback SET record = x'ffffffff0102' WHERE "
             "client_request_id = 'damaged-task-1'");
  ASSERT_TRUE(stack->Restart(Service::kFeedback).ok());
  Clients clients(*stack);
  grpc::ClientContext context;
  v1::ListFeedbackRequest list;
  list.set_user_id("damaged");
  v1::ListFeedbackResponse listed;
  const grpc::Status status =
      clients.feedback->ListFeedback(&context, list, &listed);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DATA_LOSS);
  EXPECT_TRUE(absl::StrContains(status.error_message(), "fb_"))
      << status.error_message();
  EXPECT_FALSE(absl::StrContains(status.error_message(), "SELECT"));
  EXPECT_EQ(
      Health(*stack, Service::kFeedback, "taaco.v1.FeedbackIngest.storage"),
      grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(Health(*stack, Service::kFeedback, "taaco.v1.FeedbackIngest"),
            grpc::health::v1::HealthCheckResponse::SERVING);

  // Another submission makes a retrain that cannot read the history.
  v1::SubmitFeedbackResponse response;
  ASSERT_TRUE(Submit(*clients.feedback,
                     SmallTask("damaged", 2, v1::ADAPTATION_REMIND), &response)
                  .ok());
  v1::ModelInfo info;
  const absl::Time deadline = absl::Now() + absl::Seconds(30);
  while (absl::Now() < deadline) {
    grpc::ClientContext info_context;
    v1::GetModelInfoRequest request;
    request.set_user_id("damaged");
    ASSERT_TRUE(
        clients.personalization->GetModelInfo(&info_context, request, &info)
            .ok());
    if (info.failed_training_attempts() > 0) break;
    absl::SleepFor(absl::Milliseconds(100));
  }
  EXPECT_GE(info.failed_training_attempts(), 1);
  EXPECT_TRUE(absl::StrContains(info.last_training_error(), "corrupt"))
      << info.last_training_error();
  EXPECT_GT(info.last_training_error_time().seconds(), 0);
  EXPECT_EQ(info.feedback_count(), 2);  // the last good model still serves
  v1::PredictResponse prediction;
  EXPECT_TRUE(
      Predict(*clients.personalization, SmallPredict("damaged"), &prediction)
          .ok());
}

// The newest of a user's stored models is damaged: the one before answers,
// GetModelInfo says so, and health reports the storage.
TEST(HostileInputTest, ACorruptModelBlobGivesWayToThePreviousVersion) {
  TempRoot root;
  std::unique_ptr<TaacoStack> stack =
      StartTestStack(false, {}, {}, {}, root.path());
  ASSERT_NE(stack, nullptr);
  {
    Clients clients(*stack);
    TrainedUser(clients, "blob");
    v1::SubmitFeedbackResponse response;
    ASSERT_TRUE(Submit(*clients.feedback,
                       SmallTask("blob", 1, v1::ADAPTATION_DO_NOW), &response)
                    .ok());
    ASSERT_TRUE(WaitForModel(*clients.personalization, "blob", 2).ok());
  }
  ASSERT_EQ(stack->Stop(Service::kPersonalization), 0);
  const std::string db =
      TaacoStack::DatabasePath(root.path(), Service::kPersonalization);
  ASSERT_EQ(CountRows(db, "SELECT count(*) FROM models WHERE user_id = 'blob'"),
            2);
  ExecuteSql(db,
             "UPDATE models SET blob = substr(blob, 1, length(blob) / 2)"
             " WHERE user_id = 'blob' AND version = (SELECT max(version) FROM "
             "models WHERE user_id = 'blob')");
  ASSERT_TRUE(stack->Restart(Service::kPersonalization).ok());
  Clients clients(*stack);
  v1::PredictResponse prediction;
  const grpc::Status status =
      Predict(*clients.personalization, SmallPredict("blob"), &prediction);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(prediction.model_version(), 1);
  grpc::ClientContext context;
  v1::GetModelInfoRequest request;
  request.set_user_id("blob");
  v1::ModelInfo info;
  ASSERT_TRUE(
      clients.personalization->GetModelInfo(&context, request, &info).ok());
  EXPECT_TRUE(info.serving_older_version());
  EXPECT_EQ(info.model_version(), 1);
  EXPECT_EQ(Health(*stack, Service::kPersonalization,
                   "taaco.v1.Personalization.storage"),
            grpc::health::v1::HealthCheckResponse::NOT_SERVING);

  // Retraining from the same feedback is not skipped as a repeat: the
  // stored version's blob is unusable, so a good one is written.
  grpc::ClientContext train_context;
  train_context.set_deadline(In(60));
  v1::TrainRequest train;
  train.set_user_id("blob");
  train.set_wait(true);
  v1::TrainResponse trained;
  ASSERT_TRUE(
      clients.personalization->Train(&train_context, train, &trained).ok());
  EXPECT_EQ(trained.model_version(), 3);
  ASSERT_TRUE(
      Predict(*clients.personalization, SmallPredict("blob"), &prediction)
          .ok());
  EXPECT_EQ(prediction.model_version(), 3);
}

// feedback-ingest's file on a 2 MiB tmpfs: once the disk is full,
// SubmitFeedback fails with UNAVAILABLE (no SQL in the message), and every
// submission acknowledged before is still there after a restart.
TEST(HostileInputTest, AFullDiskLosesNothingAcknowledged) {
  TempRoot root;
  const std::string mount_point = root.path() + "/small-disk";
  std::filesystem::create_directories(mount_point);
  if (mount("tmpfs", mount_point.c_str(), "tmpfs", 0, "size=2m") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root): "
                 << std::strerror(errno);
  }
  struct Unmount {
    std::string path;
    ~Unmount() { umount2(path.c_str(), MNT_DETACH); }
  } unmount{mount_point};
  const std::string data_dir = ResolveDataDir("");
  auto start = [&] {
    return testing::ServiceProcess::Start(
        "taaco-feedback-ingest",
        {"--data_dir=" + data_dir, "--personalization_addr=127.0.0.1:1"},
        "127.0.0.1:0", mount_point);
  };
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> process = start();
  ASSERT_TRUE(process.ok()) << process.status();
  std::vector<std::string> acknowledged;
  grpc::Status failure;
  {
    auto stub = v1::FeedbackIngest::NewStub(grpc::CreateChannel(
        (*process)->address(), grpc::InsecureChannelCredentials()));
    GiveSmallVocabulary(*stub, "full");
    for (int i = 0; i < 5000 && failure.ok(); ++i) {
      v1::SubmitFeedbackRequest request =
          SmallTask("full", i, v1::ADAPTATION_DO_NOW);
      request.mutable_task()->set_action(
          absl::StrCat("handling ", i, " ", std::string(900, 'x')));
      v1::SubmitFeedbackResponse response;
      failure = Submit(*stub, request, &response);
      if (failure.ok()) acknowledged.push_back(response.feedback_id());
    }
  }
  std::cout << acknowledged.size()
            << " acknowledged before: " << failure.error_code() << " "
            << failure.error_message() << "\n";
  EXPECT_EQ(failure.error_code(), grpc::StatusCode::UNAVAILABLE);
  for (const char* sql :
       {"SELECT", "INSERT", "UPDATE", "COMMIT", "feedback ("}) {
    EXPECT_FALSE(absl::StrContains(failure.error_message(), sql))
        << failure.error_message();
  }
  ASSERT_GT(acknowledged.size(), 10u);
  (*process)->Kill();
  process->reset();
  process = start();
  ASSERT_TRUE(process.ok()) << process.status();
  auto stub = v1::FeedbackIngest::NewStub(grpc::CreateChannel(
      (*process)->address(), grpc::InsecureChannelCredentials()));
  for (const std::string& id : acknowledged) {
    grpc::ClientContext context;
    v1::GetFeedbackRequest request;
    request.set_user_id("full");
    request.set_feedback_id(id);
    v1::Feedback record;
    ASSERT_TRUE(stub->GetFeedback(&context, request, &record).ok()) << id;
  }
}

// DeleteUser while the user's model trains: from the moment it returns,
// no Predict is answered for the user, and no model is stored.
TEST(HostileInputTest, ADeletedUsersModelNeverComesBack) {
  TempRoot root;
  std::unique_ptr<TaacoStack> stack = StartTestStack(
      false, {"--retrain_quiet_ms=0", "--retrain_max_delay_ms=0"}, {}, {},
      root.path());
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  const std::string db =
      TaacoStack::DatabasePath(root.path(), Service::kPersonalization);
  for (int round = 0; round < 4; ++round) {
    const std::string user = absl::StrCat("leaving-", round);
    TrainedUser(clients, user);
    for (int i = 0; i < 4; ++i) {
      v1::SubmitFeedbackResponse response;
      ASSERT_TRUE(Submit(*clients.feedback,
                         SmallTask(user, i, v1::ADAPTATION_REMIND), &response)
                      .ok());
    }
    {  // a retrain is under way now, or about to be
      grpc::ClientContext context;
      v1::TrainRequest request;
      request.set_user_id(user);
      v1::TrainResponse response;
      ASSERT_TRUE(
          clients.personalization->Train(&context, request, &response).ok());
    }
    absl::SleepFor(absl::Milliseconds(50 * round));
    {
      grpc::ClientContext context;
      v1::DeleteUserRequest request;
      request.set_user_id(user);
      v1::DeleteUserResponse response;
      ASSERT_TRUE(
          clients.feedback->DeleteUser(&context, request, &response).ok());
    }
    const absl::Time until = absl::Now() + absl::Seconds(4);
    while (absl::Now() < until) {
      v1::PredictResponse prediction;
      const grpc::Status status =
          Predict(*clients.personalization, SmallPredict(user), &prediction);
      ASSERT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION)
          << "round " << round << ": a model answered after DeleteUser";
      absl::SleepFor(absl::Milliseconds(20));
    }
    EXPECT_EQ(CountRows(db, absl::StrCat("SELECT count(*) FROM models WHERE "
                                         "user_id = '",
                                         user, "'")),
              0);
  }
}

// A stored model whose weights are NaN (damage no checksum caught): Predict
// fails with INTERNAL rather than answer DO_NOW by argmax over NaN.
TEST(HostileInputTest, AModelThatComputesNaNAnswersInternal) {
  TempRoot root;
  std::unique_ptr<TaacoStack> stack =
      StartTestStack(false, {}, {}, {}, root.path());
  ASSERT_NE(stack, nullptr);
  {
    Clients clients(*stack);
    TrainedUser(clients, "nan");
  }
  ASSERT_EQ(stack->Stop(Service::kPersonalization), 0);
  {
    absl::StatusOr<std::unique_ptr<ModelStore>> store = ModelStore::Open(
        TaacoStack::DatabasePath(root.path(), Service::kPersonalization));
    ASSERT_TRUE(store.ok()) << store.status();
    absl::StatusOr<std::optional<ModelRecord>> record =
        (*store)->Serving("nan");
    ASSERT_TRUE(record.ok() && record->has_value());
    absl::StatusOr<ModelSnapshot> model = DecodeModelSnapshot((*record)->blob);
    ASSERT_TRUE(model.ok()) << model.status();
    for (nn::Param<float>* param : model->network.Params()) {
      param->value.setConstant(std::nanf(""));
    }
    ModelRecord damaged = **record;
    damaged.blob = EncodeModelSnapshot(*model);
    ASSERT_TRUE((*store)->Put("nan", damaged).ok());
  }
  ASSERT_TRUE(stack->Restart(Service::kPersonalization).ok());
  Clients clients(*stack);
  v1::PredictResponse response;
  const grpc::Status status =
      Predict(*clients.personalization, SmallPredict("nan"), &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INTERNAL)
      << status.error_message();
  EXPECT_EQ(response.adaptation(), v1::ADAPTATION_UNSPECIFIED);
}

// SIGTERM while a thousand misses wait for a slow LLM: the service exits
// within seconds and starts no LLM request after the signal.
TEST(HostileInputTest, ShutdownDropsQueuedLlmWork) {
  testing::FakeLlmServer llm([](const std::string&, const nlohmann::json&) {
    testing::FakeReply reply = testing::FakeReply::Chat("6");
    reply.delay = absl::Seconds(2);
    return reply;
  });
  ASSERT_TRUE(llm.Start().ok());
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> scoring =
      testing::ServiceProcess::Start(
          "taaco-concept-scoring",
          {"--llm_base_url=" + llm.base_url(), "--llm_concurrency=4",
           "--llm_requests_per_second=0"});
  ASSERT_TRUE(scoring.ok()) << scoring.status();
  std::thread caller([address = (*scoring)->address()] {
    auto stub = v1::ConceptScoring::NewStub(
        grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
    v1::ScoreRequest request;
    for (int i = 0; i < 1000; ++i) {
      v1::ScoreQuery* query = request.add_queries();
      query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
      query->set_component(absl::StrCat("widget ", i));
      query->set_concept_text("is fragile");
    }
    grpc::ClientContext context;
    context.set_deadline(In(60));
    v1::ScoreResponse response;
    stub->Score(&context, request, &response);
  });
  absl::SleepFor(absl::Seconds(1));
  const auto start = std::chrono::steady_clock::now();
  const int exit_status = (*scoring)->Stop();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  const int64_t asked = llm.requests();
  caller.join();
  absl::SleepFor(absl::Seconds(1));
  std::cout << "SIGTERM with 1,000 queued misses: exit " << exit_status
            << " after " << seconds << " s; " << asked << " LLM requests\n";
  EXPECT_EQ(exit_status, 0);
  EXPECT_LT(seconds, 5);
  EXPECT_LE(asked, 8);
  EXPECT_EQ(llm.requests(), asked);
}

}  // namespace
}  // namespace taaco
