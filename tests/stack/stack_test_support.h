#ifndef TAACO_TESTS_STACK_STACK_TEST_SUPPORT_H_
#define TAACO_TESTS_STACK_STACK_TEST_SUPPORT_H_

// Helpers for tests that drive the three service binaries (TaacoStack).
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/testing/service_process.h"
#include "common/testing/taaco_stack.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/channel.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

namespace taaco::testing {

// Whether this build runs under ASan or TSan: its code is several times
// slower, and its resident memory is mostly the sanitizer's.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kUnderSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
inline constexpr bool kUnderSanitizer = true;
#else
inline constexpr bool kUnderSanitizer = false;
#endif
#else
inline constexpr bool kUnderSanitizer = false;
#endif
// How much longer waits for the services' work may be in such a build.
inline constexpr int kSlowdown = kUnderSanitizer ? 8 : 1;

std::chrono::system_clock::time_point In(int seconds);

// A channel to one service of the stack: over TLS with `token` (none if
// empty) and, if `with_certificate`, the operator's client certificate when
// the service runs secure; plaintext otherwise.
std::shared_ptr<grpc::Channel> StackChannel(const TaacoStack& stack,
                                            TaacoStack::Service service,
                                            const std::string& token,
                                            bool with_certificate = true);

// A token of the stack's key (a test failure if it cannot be made).
std::string StackToken(const TaacoStack& stack, const std::string& role,
                       const std::vector<std::string>& users = {},
                       int ttl_seconds = 3600);

// A client stub per service of a running stack, as an operator (who may
// call everything) unless given another token.
struct Clients {
  explicit Clients(const TaacoStack& stack);
  Clients(const TaacoStack& stack, const std::string& token,
          bool with_certificate = true);
  std::unique_ptr<v1::FeedbackIngest::Stub> feedback;
  std::unique_ptr<v1::Personalization::Stub> personalization;
  std::unique_ptr<v1::ConceptScoring::Stub> scoring;
};

// The stack with the dataset's factory vocabulary (and its ratings if
// `import_scores`), retrains sent after 200 ms of quiet; null on failure
// (reported as a test failure).
std::unique_ptr<TaacoStack> StartTestStack(
    bool import_scores, std::vector<std::string> feedback_flags = {},
    std::vector<std::string> personalization_flags = {},
    std::vector<std::string> scoring_flags = {}, std::string root = "");

// Polls until the user's serving model was trained from `feedback_count`
// records and no training is pending (the timeout is scaled by kSlowdown).
absl::StatusOr<v1::ModelInfo> WaitForModel(v1::Personalization::Stub& stub,
                                           const std::string& user,
                                           int feedback_count,
                                           int timeout_seconds = 120);

// A small vocabulary built here, in the dataset's all_concepts.json form.
extern const char kSmallVocabulary[];

// Feedback on one small task (index picks the object and location) whose
// explanation is (object, "is sharp").
v1::SubmitFeedbackRequest SmallTask(const std::string& user, int index,
                                    v1::Adaptation adaptation);

// `user`'s feedback, oldest first (one page: at most 1000 records).
absl::StatusOr<std::vector<v1::Feedback>> ListUserFeedback(
    v1::FeedbackIngest::Stub& stub, const std::string& user);

// One channel balancing round robin over `addresses` (HOST:PORT each), as
// a caller reaching every endpoint of a headless Service.
std::shared_ptr<grpc::Channel> RoundRobinChannel(
    const std::vector<std::string>& addresses);

// One service binary started on `listen` (plaintext, no tokens) as a test
// drives replicas by hand; null, reported as a test failure, if it did not
// start.
std::unique_ptr<ServiceProcess> StartService(
    const std::string& binary, std::vector<std::string> flags,
    const std::string& listen = "127.0.0.1:0",
    const std::string& log_file = "");

// concept-scoring, two personalization replicas sharing one new PostgreSQL
// database, and feedback-ingest (on another) sending its retrains to the
// replica `retrains_to` (0 or 1): plaintext, no tokens.
struct PersonalizationReplicas {
  std::unique_ptr<ServiceProcess> scoring;
  std::unique_ptr<ServiceProcess> replicas[2];
  std::unique_ptr<ServiceProcess> feedback;
  std::unique_ptr<v1::Personalization::Stub> personalization[2];
  std::unique_ptr<v1::FeedbackIngest::Stub> feedback_stub;
};
// Null, reported as a test failure, if one of them did not start.
std::unique_ptr<PersonalizationReplicas> StartPersonalizationReplicas(
    int retrains_to);

grpc::Status Submit(v1::FeedbackIngest::Stub& stub,
                    const v1::SubmitFeedbackRequest& request,
                    v1::SubmitFeedbackResponse* response);

// ImportPersona of the small vocabulary with one task for `user`.
v1::ImportPersonaRequest SmallVocabularyImport(const std::string& user);
// Gives `user` the small vocabulary (ImportPersona with one task).
void GiveSmallVocabulary(v1::FeedbackIngest::Stub& stub,
                         const std::string& user);

// Submits SmallTask(user, i, adaptation) for i < count; false (and a test
// failure) if one is refused.
bool SubmitSmallTasks(v1::FeedbackIngest::Stub& stub, const std::string& user,
                      int count, v1::Adaptation adaptation);

// The small Predict while "user is asleep" holds and "guests are present"
// does not, asking for 3 explanations.
v1::PredictRequest SmallPredictWhileAsleep(const std::string& user);

// One page of `user`'s decisions (a test failure if the call fails).
v1::ListDecisionsResponse ListDecisions(v1::Personalization::Stub& stub,
                                        const std::string& user);
// The user's decisions once `decision_id` is among them (the journal
// writes within about a second of the answer); a test failure if it never
// is.
v1::ListDecisionsResponse ListDecisionsOnceRecorded(
    v1::Personalization::Stub& stub, const std::string& user,
    const std::string& decision_id);

// A Predict of one small task (a knife in the kitchen) for `user`.
v1::PredictRequest SmallPredict(const std::string& user);
grpc::Status Predict(v1::Personalization::Stub& stub,
                     const v1::PredictRequest& request,
                     v1::PredictResponse* response);

// The small Predict with no state given, answered (a test failure if not).
v1::PredictResponse PredictSmallTask(v1::Personalization::Stub& stub,
                                     const std::string& user);
// GetModelInfo of `user` (a test failure if the call fails).
v1::ModelInfo GetModelInfo(v1::Personalization::Stub& stub,
                           const std::string& user);
// RollbackModel of `user` to `version`.
grpc::Status RollbackModel(v1::Personalization::Stub& stub,
                           const std::string& user, int64_t version,
                           v1::ModelInfo* info);

// A user with the small vocabulary and a trained model.
void TrainedUser(Clients& clients, const std::string& user);

// The health service's answer for `service` (a full name, its ".storage"
// entry, or "" for the whole server) of the stack's service `of`: asked
// over TLS without a token, as it is public; SERVICE_UNKNOWN if the call
// fails.
grpc::health::v1::HealthCheckResponse::ServingStatus Health(
    const TaacoStack& stack, TaacoStack::Service of,
    const std::string& service);

// Every sample of a scrape of http://127.0.0.1:port/metrics, the way
// Prometheus reads it: "name{labels}" (labels as the text format writes
// them, sorted by name) to value.
std::map<std::string, double> Scrape(int port);
// The sample's value; a test failure and -1 if there is none.
double Value(const std::map<std::string, double>& samples,
             const std::string& key);

// Train / TrainPrior with wait set, reported as a test failure if the call
// fails (the deadline is scaled by kSlowdown).
v1::TrainResponse TrainAndWait(Clients& clients, const std::string& user);
v1::TrainResponse TrainPriorAndWait(Clients& clients);

// What a command prints (stdout and stderr) and its exit status.
struct CommandOutcome {
  std::string output;
  int exit_status = -1;  // -1 if it did not exit normally
};
CommandOutcome RunCommand(const std::string& command);

// A process's resident memory, from /proc/<pid>/status (bytes).
int64_t ResidentBytes(pid_t pid);
// The peak of the same since start or the last ResetPeakResident (VmHWM),
// and the reset (the peak becomes what is resident now).
int64_t PeakResidentBytes(pid_t pid);
void ResetPeakResident(pid_t pid);

}  // namespace taaco::testing

#endif  // TAACO_TESTS_STACK_STACK_TEST_SUPPORT_H_
