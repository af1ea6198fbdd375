#include "tests/stack/stack_test_support.h"

#include <curl/curl.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "common/client/channel_security.h"
#include "common/testing/postgres_server.h"
#include "common/util/data_dir.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"

namespace taaco::testing {

using Service = TaacoStack::Service;

std::chrono::system_clock::time_point In(int seconds) {
  return std::chrono::system_clock::now() + std::chrono::seconds(seconds);
}

std::shared_ptr<grpc::Channel> StackChannel(const TaacoStack& stack,
                                            Service service,
                                            const std::string& token,
                                            bool with_certificate) {
  ChannelSecurityOptions options;
  if (stack.secure(service)) {
    options.tls_ca = stack.ca_file();
    options.token = token;
    if (with_certificate) {
      options.tls_client_cert = stack.client_cert_file("operator");
      options.tls_client_key = stack.client_key_file("operator");
    }
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      MakeServiceChannel(stack.address(service), options);
  EXPECT_TRUE(channel.ok()) << channel.status();
  return channel.ok() ? *channel : nullptr;
}

std::string StackToken(const TaacoStack& stack, const std::string& role,
                       const std::vector<std::string>& users, int ttl_seconds) {
  absl::StatusOr<std::string> token =
      stack.IssueToken(role, "test-" + role, users, ttl_seconds);
  EXPECT_TRUE(token.ok()) << token.status();
  return token.ok() ? *token : "";
}

Clients::Clients(const TaacoStack& stack)
    : Clients(stack, StackToken(stack, "operator")) {}

Clients::Clients(const TaacoStack& stack, const std::string& token,
                 bool with_certificate)
    : feedback(v1::FeedbackIngest::NewStub(
          StackChannel(stack, Service::kFeedback, token, with_certificate))),
      personalization(v1::Personalization::NewStub(StackChannel(
          stack, Service::kPersonalization, token, with_certificate))),
      scoring(v1::ConceptScoring::NewStub(
          StackChannel(stack, Service::kScoring, token, with_certificate))) {}

std::unique_ptr<TaacoStack> StartTestStack(
    bool import_scores, std::vector<std::string> feedback_flags,
    std::vector<std::string> personalization_flags,
    std::vector<std::string> scoring_flags, std::string root) {
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  if (import_scores)
    options.import_scores = options.data_dir + "/concept_scores";
  // First, so that the caller's flags override it.
  options.feedback_flags = {"--retrain_quiet_ms=200"};
  options.feedback_flags.insert(options.feedback_flags.end(),
                                feedback_flags.begin(), feedback_flags.end());
  options.personalization_flags = std::move(personalization_flags);
  options.scoring_flags = std::move(scoring_flags);
  options.root = std::move(root);
  absl::StatusOr<std::unique_ptr<TaacoStack>> stack =
      TaacoStack::Start(options);
  EXPECT_TRUE(stack.ok()) << stack.status();
  return stack.ok() ? std::move(*stack) : nullptr;
}

// Polls until the user's serving model was trained from `feedback_count`
// records and no training is pending.
absl::StatusOr<v1::ModelInfo> WaitForModel(v1::Personalization::Stub& stub,
                                           const std::string& user,
                                           int feedback_count,
                                           int timeout_seconds) {
  const absl::Time deadline =
      absl::Now() + absl::Seconds(timeout_seconds * kSlowdown);
  v1::ModelInfo info;
  while (absl::Now() < deadline) {
    grpc::ClientContext context;
    context.set_deadline(In(5));
    v1::GetModelInfoRequest request;
    request.set_user_id(user);
    if (stub.GetModelInfo(&context, request, &info).ok() &&
        info.model_version() > 0 && info.feedback_count() == feedback_count &&
        !info.training_in_progress()) {
      return info;
    }
    absl::SleepFor(absl::Milliseconds(100));
  }
  return absl::DeadlineExceededError(
      absl::StrCat("no model for ", user, " from ", feedback_count,
                   " records; last: ", info.ShortDebugString()));
}

const char kSmallVocabulary[] = R"({
  "input": {
    "action": ["is noisy", "is quick to do"],
    "activity": ["is a chore"],
    "object": ["is sharp", "is fragile"],
    "location": ["is outdoors"]
  },
  "context": ["user is asleep", "guests are present", "weekend"],
  "output": ["do_now", "do_later", "remind", "no_action"]
})";

v1::SubmitFeedbackRequest SmallTask(const std::string& user, int index,
                                    v1::Adaptation adaptation) {
  static const char* const kObjects[] = {"knife",    "glass", "towel",
                                         "scissors", "plate", "broom"};
  v1::SubmitFeedbackRequest request;
  request.set_user_id(user);
  request.set_client_request_id(absl::StrCat(user, "-task-", index));
  v1::Task* task = request.mutable_task();
  task->set_action(
      absl::StrCat("handling the ", kObjects[index % 6], " ", index));
  task->set_activity("tidying up");
  task->add_objects(kObjects[index % 6]);
  task->add_locations(index % 2 == 0 ? "kitchen" : "garden");
  v1::Preference* preference = request.add_preferences();
  preference->set_adaptation(adaptation);
  v1::ConceptRef* why = preference->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component(kObjects[index % 6]);
  why->set_concept_text("is sharp");
  return request;
}

absl::StatusOr<std::vector<v1::Feedback>> ListUserFeedback(
    v1::FeedbackIngest::Stub& stub, const std::string& user) {
  v1::ListFeedbackRequest request;
  request.set_user_id(user);
  request.set_page_size(1000);
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::ListFeedbackResponse response;
  if (grpc::Status status = stub.ListFeedback(&context, request, &response);
      !status.ok()) {
    return absl::UnavailableError("ListFeedback: " + status.error_message());
  }
  return std::vector<v1::Feedback>(response.feedback().begin(),
                                   response.feedback().end());
}

std::shared_ptr<grpc::Channel> RoundRobinChannel(
    const std::vector<std::string>& addresses) {
  grpc::ChannelArguments arguments;
  arguments.SetLoadBalancingPolicyName("round_robin");
  return grpc::CreateCustomChannel("ipv4:" + absl::StrJoin(addresses, ","),
                                   grpc::InsecureChannelCredentials(),
                                   arguments);
}

bool SubmitSmallTasks(v1::FeedbackIngest::Stub& stub, const std::string& user,
                      int count, v1::Adaptation adaptation) {
  for (int i = 0; i < count; ++i) {
    v1::SubmitFeedbackResponse response;
    const grpc::Status status =
        Submit(stub, SmallTask(user, i, adaptation), &response);
    if (!status.ok()) {
      ADD_FAILURE() << "task " << i << ": " << status.error_message();
      return false;
    }
  }
  return true;
}

v1::PredictRequest SmallPredictWhileAsleep(const std::string& user) {
  v1::PredictRequest request = SmallPredict(user);
  request.set_num_explanations(3);
  v1::StateVariable* asleep = request.mutable_state()->add_variables();
  asleep->set_name("user is asleep");
  asleep->set_value(true);
  v1::StateVariable* guests = request.mutable_state()->add_variables();
  guests->set_name("guests are present");
  guests->set_value(false);
  return request;
}

v1::ListDecisionsResponse ListDecisions(v1::Personalization::Stub& stub,
                                        const std::string& user) {
  v1::ListDecisionsRequest request;
  request.set_user_id(user);
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::ListDecisionsResponse response;
  const grpc::Status status = stub.ListDecisions(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

v1::ListDecisionsResponse ListDecisionsOnceRecorded(
    v1::Personalization::Stub& stub, const std::string& user,
    const std::string& decision_id) {
  v1::ListDecisionsResponse listed;
  for (int attempt = 0; attempt < 100 * kSlowdown; ++attempt) {
    listed = ListDecisions(stub, user);
    for (const v1::Decision& decision : listed.decisions()) {
      if (decision.decision_id() == decision_id) return listed;
    }
    absl::SleepFor(absl::Milliseconds(100));
  }
  ADD_FAILURE() << "decision " << decision_id << " never listed";
  return listed;
}

v1::PredictResponse PredictSmallTask(v1::Personalization::Stub& stub,
                                     const std::string& user) {
  v1::PredictRequest request = SmallPredict(user);
  request.clear_state();
  v1::PredictResponse answer;
  const grpc::Status status = Predict(stub, request, &answer);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return answer;
}

v1::ModelInfo GetModelInfo(v1::Personalization::Stub& stub,
                           const std::string& user) {
  grpc::ClientContext context;
  context.set_deadline(In(20));
  v1::GetModelInfoRequest request;
  request.set_user_id(user);
  v1::ModelInfo info;
  const grpc::Status status = stub.GetModelInfo(&context, request, &info);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return info;
}

grpc::Status RollbackModel(v1::Personalization::Stub& stub,
                           const std::string& user, int64_t version,
                           v1::ModelInfo* info) {
  grpc::ClientContext context;
  context.set_deadline(In(20));
  v1::RollbackModelRequest request;
  request.set_user_id(user);
  request.set_version(version);
  return stub.RollbackModel(&context, request, info);
}

std::unique_ptr<ServiceProcess> StartService(const std::string& binary,
                                             std::vector<std::string> flags,
                                             const std::string& listen,
                                             const std::string& log_file) {
  absl::StatusOr<std::unique_ptr<ServiceProcess>> process =
      ServiceProcess::Start(binary, std::move(flags), listen, "", log_file);
  EXPECT_TRUE(process.ok()) << binary << ": " << process.status();
  return process.ok() ? std::move(*process) : nullptr;
}

std::unique_ptr<PersonalizationReplicas> StartPersonalizationReplicas(
    int retrains_to) {
  absl::StatusOr<std::string> feedback_db = NewDatabaseOnSharedServer();
  absl::StatusOr<std::string> models_db = NewDatabaseOnSharedServer();
  EXPECT_TRUE(feedback_db.ok() && models_db.ok());
  if (!feedback_db.ok() || !models_db.ok()) return nullptr;
  auto stack = std::make_unique<PersonalizationReplicas>();
  stack->scoring = StartService("taaco-concept-scoring", {});
  if (stack->scoring == nullptr) return nullptr;
  const std::string feedback_address =
      absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort());
  const std::vector<std::string> flags = {
      absl::StrCat("--db=", *models_db),
      "--scoring_addr=" + stack->scoring->address(),
      "--feedback_addr=" + feedback_address, "--prior_retrain_interval=0"};
  for (int i = 0; i < 2; ++i) {
    stack->replicas[i] = StartService("taaco-personalization", flags);
    if (stack->replicas[i] == nullptr) return nullptr;
    stack->personalization[i] =
        v1::Personalization::NewStub(grpc::CreateChannel(
            stack->replicas[i]->address(), grpc::InsecureChannelCredentials()));
  }
  stack->feedback = StartService(
      "taaco-feedback-ingest",
      {absl::StrCat("--db=", *feedback_db),
       "--personalization_addr=" + stack->replicas[retrains_to]->address(),
       "--retrain_quiet_ms=100", "--data_dir=" + ResolveDataDir("")},
      feedback_address);
  if (stack->feedback == nullptr) return nullptr;
  stack->feedback_stub = v1::FeedbackIngest::NewStub(grpc::CreateChannel(
      stack->feedback->address(), grpc::InsecureChannelCredentials()));
  return stack;
}

grpc::Status Submit(v1::FeedbackIngest::Stub& stub,
                    const v1::SubmitFeedbackRequest& request,
                    v1::SubmitFeedbackResponse* response) {
  grpc::ClientContext context;
  context.set_deadline(In(10));
  return stub.SubmitFeedback(&context, request, response);
}

v1::ImportPersonaRequest SmallVocabularyImport(const std::string& user) {
  v1::ImportPersonaRequest request;
  request.set_user_id(user);
  request.set_all_concepts_json(kSmallVocabulary);
  request.set_preferences_jsonl(
      R"({"action": "sweeping the porch", "activity": "tidying up", "object": ["broom"], )"
      R"("location": ["garden"], "preferences": [{"action": "do now", "conditions": [], )"
      R"("explanations": [["activity", "tidying up", "is a chore"]], "explanations_opposing": []}]})");
  return request;
}

// Gives `user` the small vocabulary (ImportPersona with one task).
void GiveSmallVocabulary(v1::FeedbackIngest::Stub& stub,
                         const std::string& user) {
  const v1::ImportPersonaRequest request = SmallVocabularyImport(user);
  grpc::ClientContext context;
  v1::ImportPersonaResponse response;
  ASSERT_TRUE(stub.ImportPersona(&context, request, &response).ok());
}

v1::PredictRequest SmallPredict(const std::string& user) {
  v1::PredictRequest request;
  request.set_user_id(user);
  request.mutable_task()->set_action("handling the knife");
  request.mutable_task()->set_activity("tidying up");
  request.mutable_task()->add_objects("knife");
  request.mutable_task()->add_locations("kitchen");
  return request;
}

grpc::Status Predict(v1::Personalization::Stub& stub,
                     const v1::PredictRequest& request,
                     v1::PredictResponse* response) {
  grpc::ClientContext context;
  context.set_deadline(In(30));
  return stub.Predict(&context, request, response);
}

// A user with the small vocabulary and a trained model.
void TrainedUser(Clients& clients, const std::string& user) {
  GiveSmallVocabulary(*clients.feedback, user);
  ASSERT_TRUE(WaitForModel(*clients.personalization, user, 1).ok());
}

v1::TrainResponse TrainAndWait(Clients& clients, const std::string& user) {
  v1::TrainRequest request;
  request.set_user_id(user);
  request.set_wait(true);
  grpc::ClientContext context;
  context.set_deadline(In(600 * kSlowdown));
  v1::TrainResponse response;
  const grpc::Status status =
      clients.personalization->Train(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

v1::TrainResponse TrainPriorAndWait(Clients& clients) {
  v1::TrainPriorRequest request;
  request.set_wait(true);
  grpc::ClientContext context;
  context.set_deadline(In(600 * kSlowdown));
  v1::TrainResponse response;
  const grpc::Status status =
      clients.personalization->TrainPrior(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

grpc::health::v1::HealthCheckResponse::ServingStatus Health(
    const TaacoStack& stack, TaacoStack::Service of,
    const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(
      StackChannel(stack, of, /*token=*/"", /*with_certificate=*/false));
  grpc::ClientContext context;
  context.set_deadline(In(5));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  return status.ok() ? response.status()
                     : grpc::health::v1::HealthCheckResponse::SERVICE_UNKNOWN;
}

namespace {

size_t Append(char* data, size_t size, size_t count, void* out) {
  static_cast<std::string*>(out)->append(data, size * count);
  return size * count;
}

}  // namespace

// Every sample of a scrape: "name{labels}" (labels as the text format
// writes them, sorted by name) to value.
std::map<std::string, double> Scrape(int port) {
  std::string body;
  CURL* curl = curl_easy_init();
  const std::string url = absl::StrCat("http://127.0.0.1:", port, "/metrics");
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, Append);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &body);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT, 10L);
  const CURLcode code = curl_easy_perform(curl);
  long status = 0;
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
  curl_easy_cleanup(curl);
  EXPECT_EQ(code, CURLE_OK) << url;
  EXPECT_EQ(status, 200) << url;
  std::map<std::string, double> samples;
  std::istringstream lines(body);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    double value = 0;
    if (space == std::string::npos ||
        !absl::SimpleAtod(line.substr(space + 1), &value)) {
      ADD_FAILURE() << "not a sample: " << line;
      continue;
    }
    samples[line.substr(0, space)] = value;
  }
  return samples;
}

double Value(const std::map<std::string, double>& samples,
             const std::string& key) {
  auto it = samples.find(key);
  EXPECT_NE(it, samples.end()) << "no sample " << key;
  return it == samples.end() ? -1 : it->second;
}

CommandOutcome RunCommand(const std::string& command) {
  CommandOutcome outcome;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return outcome;
  char buffer[4096];
  size_t read;
  while ((read = fread(buffer, 1, sizeof(buffer), pipe)) > 0) {
    outcome.output.append(buffer, read);
  }
  const int status = pclose(pipe);
  outcome.exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return outcome;
}

namespace {

// A "Name:   123 kB" line of /proc/<pid>/status, in bytes; -1 if absent.
int64_t StatusBytes(pid_t pid, absl::string_view name) {
  std::ifstream status(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status, line)) {
    if (absl::StartsWith(line, name) && line.size() > name.size() &&
        line[name.size()] == ':') {
      std::istringstream fields(line.substr(name.size() + 1));
      int64_t kilobytes = 0;
      fields >> kilobytes;
      return kilobytes * 1024;
    }
  }
  return -1;
}

}  // namespace

int64_t ResidentBytes(pid_t pid) { return StatusBytes(pid, "VmRSS"); }

int64_t PeakResidentBytes(pid_t pid) { return StatusBytes(pid, "VmHWM"); }

void ResetPeakResident(pid_t pid) {
  std::ofstream(absl::StrCat("/proc/", pid, "/clear_refs")) << "5";
}

}  // namespace taaco::testing
