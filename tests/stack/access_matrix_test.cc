// Who may call what, against the three real binaries over TLS: every RPC of
// every service, called by every kind of caller for the user its token
// names (u1) and for another (u2), gives the outcome of the README's role
// matrix. The matrix is written out here by hand, from the README, rather
// than read from the code that enforces it, so that a change to either
// shows up as a failure. Then the transport: plaintext, missing client
// certificates, a foreign CA, unsafe listening flags and revocation.
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/auth/principal.h"
#include "common/auth/token_inspection.h"
#include "common/auth/token_issuer.h"
#include "common/client/channel_security.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"
#include "tools/grpc_call/reflection_client.h"

namespace taaco {
namespace {

using ::taaco::testing::In;
using ::taaco::testing::StackToken;
using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;

constexpr char kU1[] = "matrix-u1";
constexpr char kU2[] = "matrix-u2";

// The callers of the matrix. Robots and caregivers act for kU1 only.
enum class Caller {
  kNoToken,
  kExpired,
  kRevoked,
  kWrongSignature,
  kRobot,
  kCaregiver,
  kService,
  kOperator,
};
const Caller kAllCallers[] = {Caller::kNoToken, Caller::kExpired,
                              Caller::kRevoked, Caller::kWrongSignature,
                              Caller::kRobot,   Caller::kCaregiver,
                              Caller::kService, Caller::kOperator};

const char* CallerName(Caller caller) {
  switch (caller) {
    case Caller::kNoToken:
      return "no token";
    case Caller::kExpired:
      return "expired";
    case Caller::kRevoked:
      return "revoked";
    case Caller::kWrongSignature:
      return "wrong signature";
    case Caller::kRobot:
      return "robot for u1";
    case Caller::kCaregiver:
      return "caregiver for u1";
    case Caller::kService:
      return "service";
    case Caller::kOperator:
      return "operator";
  }
  return "?";
}

// One RPC: which service serves it, which roles the README allows, whether
// robots and caregivers are limited to their users, and a call of it.
struct Rpc {
  std::string name;
  Service service;
  std::set<Caller> allowed;
  bool per_user;
  std::function<grpc::Status(std::shared_ptr<grpc::Channel>,
                             const std::string& user)>
      call;
};

template <typename Stub, typename Request, typename Response>
grpc::Status Invoke(std::shared_ptr<grpc::Channel> channel,
                    grpc::Status (Stub::*method)(grpc::ClientContext*,
                                                 const Request&, Response*),
                    const Request& request) {
  Stub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(In(30 * testing::kSlowdown));
  Response response;
  return (stub.*method)(&context, request, &response);
}

v1::Task SmallTaskOf(const std::string& user) {
  return testing::SmallTask(user, 0, v1::ADAPTATION_DO_NOW).task();
}

std::vector<Rpc> AllRpcs() {
  using F = v1::FeedbackIngest::Stub;
  using P = v1::Personalization::Stub;
  using S = v1::ConceptScoring::Stub;
  const Caller robot = Caller::kRobot, caregiver = Caller::kCaregiver,
               service = Caller::kService, op = Caller::kOperator;
  std::vector<Rpc> rpcs;
  // Personalization.
  rpcs.push_back(
      {"Predict",
       Service::kPersonalization,
       {robot, caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::PredictRequest r;
         r.set_user_id(user);
         *r.mutable_task() = SmallTaskOf(user);
         return Invoke(c, &P::Predict, r);
       }});
  rpcs.push_back(
      {"PredictBatch",
       Service::kPersonalization,
       {robot, caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::PredictBatchRequest r;
         r.set_user_id(user);
         *r.add_items()->mutable_task() = SmallTaskOf(user);
         return Invoke(c, &P::PredictBatch, r);
       }});
  rpcs.push_back(
      {"GetModelInfo",
       Service::kPersonalization,
       {robot, caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::GetModelInfoRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::GetModelInfo, r);
       }});
  rpcs.push_back(
      {"Train",
       Service::kPersonalization,
       {service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::TrainRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::Train, r);
       }});
  rpcs.push_back(
      {"DeleteModel",
       Service::kPersonalization,
       {service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::DeleteModelRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::DeleteModel, r);
       }});
  rpcs.push_back(
      {"RollbackModel",
       Service::kPersonalization,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::RollbackModelRequest r;
         r.set_user_id(user);
         r.set_version(1);
         return Invoke(c, &P::RollbackModel, r);
       }});
  rpcs.push_back(
      {"UnpinModel",
       Service::kPersonalization,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::UnpinModelRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::UnpinModel, r);
       }});
  rpcs.push_back({"TrainPrior",
                  Service::kPersonalization,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &P::TrainPrior, v1::TrainPriorRequest());
                  }});
  // Feedback-ingest.
  rpcs.push_back(
      {"SubmitFeedback",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         return Invoke(c, &F::SubmitFeedback,
                       testing::SmallTask(user, 1, v1::ADAPTATION_REMIND));
       }});
  rpcs.push_back(
      {"ListFeedback",
       Service::kFeedback,
       {caregiver, service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::ListFeedbackRequest r;
         r.set_user_id(user);
         return Invoke(c, &F::ListFeedback, r);
       }});
  rpcs.push_back(
      {"GetFeedback",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::GetFeedbackRequest r;
         r.set_user_id(user);
         r.set_feedback_id("fb_0000000000000000");
         return Invoke(c, &F::GetFeedback, r);
       }});
  rpcs.push_back(
      {"DeleteFeedback",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::DeleteFeedbackRequest r;
         r.set_user_id(user);
         r.set_feedback_id("fb_0000000000000000");
         return Invoke(c, &F::DeleteFeedback, r);
       }});
  rpcs.push_back(
      {"AddConcept",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::AddConceptRequest r;
         r.set_user_id(user);
         r.mutable_definition()->set_component_type(v1::COMPONENT_TYPE_OBJECT);
         r.mutable_definition()->set_concept_text("is heavy");
         return Invoke(c, &F::AddConcept, r);
       }});
  rpcs.push_back(
      {"GetVocabulary",
       Service::kFeedback,
       {caregiver, service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::GetVocabularyRequest r;
         r.set_user_id(user);
         return Invoke(c, &F::GetVocabulary, r);
       }});
  rpcs.push_back(
      {"DeleteUser",
       Service::kFeedback,
       {op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::DeleteUserRequest r;
         r.set_user_id(user);
         return Invoke(c, &F::DeleteUser, r);
       }});
  rpcs.push_back(
      {"ImportPersona",
       Service::kFeedback,
       {op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::ImportPersonaRequest r;
         r.set_user_id(user);
         r.set_all_concepts_json(testing::kSmallVocabulary);
         return Invoke(c, &F::ImportPersona, r);
       }});
  rpcs.push_back(
      {"SetPriorConsent",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::SetPriorConsentRequest r;
         r.set_user_id(user);
         r.set_contribute(false);
         return Invoke(c, &F::SetPriorConsent, r);
       }});
  rpcs.push_back(
      {"GetPriorConsent",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::GetPriorConsentRequest r;
         r.set_user_id(user);
         return Invoke(c, &F::GetPriorConsent, r);
       }});
  rpcs.push_back({"ListPriorContributors",
                  Service::kFeedback,
                  {service, op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &F::ListPriorContributors,
                                  v1::ListPriorContributorsRequest());
                  }});
  // Concept-scoring: shared by every household, no user in the request.
  rpcs.push_back({"Score",
                  Service::kScoring,
                  {service, op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    v1::ScoreRequest r;
                    v1::ScoreQuery* q = r.add_queries();
                    q->set_component_type(v1::COMPONENT_TYPE_OBJECT);
                    q->set_component("knife");
                    q->set_concept_text("is sharp");
                    return Invoke(c, &S::Score, r);
                  }});
  rpcs.push_back({"Embed",
                  Service::kScoring,
                  {service, op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    v1::EmbedRequest r;
                    r.add_texts("is sharp");
                    return Invoke(c, &S::Embed, r);
                  }});
  rpcs.push_back({"ImportScores",
                  Service::kScoring,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    v1::ImportScoresRequest r;
                    r.set_scorer("matrix test");
                    return Invoke(c, &S::ImportScores, r);
                  }});
  rpcs.push_back({"GetStats",
                  Service::kScoring,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &S::GetStats, v1::GetStatsRequest());
                  }});
  // The decision journal, corrections and the audit logs.
  rpcs.push_back(
      {"ListDecisions",
       Service::kPersonalization,
       {robot, caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::ListDecisionsRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::ListDecisions, r);
       }});
  rpcs.push_back(
      {"SuggestQuestions",
       Service::kPersonalization,
       {robot, caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::SuggestQuestionsRequest r;
         r.set_user_id(user);
         v1::Task* task = r.add_candidates();
         task->set_action("handling the knife");
         task->set_activity("tidying up");
         return Invoke(c, &P::SuggestQuestions, r);
       }});
  rpcs.push_back(
      {"GetDecision",
       Service::kPersonalization,
       {robot, caregiver, service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::GetDecisionRequest r;
         r.set_user_id(user);
         r.set_decision_id("dec_0");
         return Invoke(c, &P::GetDecision, r);
       }});
  rpcs.push_back(
      {"DeleteDecisions",
       Service::kPersonalization,
       {service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::DeleteDecisionsRequest r;
         r.set_user_id(user);
         return Invoke(c, &P::DeleteDecisions, r);
       }});
  rpcs.push_back(
      {"CorrectDecision",
       Service::kFeedback,
       {caregiver, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::CorrectDecisionRequest r;
         r.set_user_id(user);
         r.set_decision_id("dec_0");
         r.set_adaptation(v1::ADAPTATION_DO_LATER);
         r.set_client_request_id("matrix-correction");
         return Invoke(c, &F::CorrectDecision, r);
       }});
  rpcs.push_back(
      {"ListCorrections",
       Service::kFeedback,
       {service, op},
       true,
       [](std::shared_ptr<grpc::Channel> c, const std::string& user) {
         v1::ListCorrectionsRequest r;
         r.set_user_id(user);
         r.add_decision_ids("dec_0");
         return Invoke(c, &F::ListCorrections, r);
       }});
  rpcs.push_back({"ListAuditEvents (personalization)",
                  Service::kPersonalization,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &P::ListAuditEvents,
                                  v1::ListAuditEventsRequest());
                  }});
  rpcs.push_back({"ListAuditEvents (feedback-ingest)",
                  Service::kFeedback,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &F::ListAuditEvents,
                                  v1::ListAuditEventsRequest());
                  }});
  rpcs.push_back({"ListAuditEvents (concept-scoring)",
                  Service::kScoring,
                  {op},
                  false,
                  [](std::shared_ptr<grpc::Channel> c, const std::string&) {
                    return Invoke(c, &S::ListAuditEvents,
                                  v1::ListAuditEventsRequest());
                  }});
  return rpcs;
}

class AccessMatrixTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = testing::StartTestStack(/*import_scores=*/false).release();
    ASSERT_NE(stack_, nullptr);
    ASSERT_TRUE(stack_->secure(Service::kScoring) &&
                stack_->secure(Service::kPersonalization) &&
                stack_->secure(Service::kFeedback));
    testing::Clients operator_clients(*stack_);
    for (const char* user : {kU1, kU2}) {
      testing::GiveSmallVocabulary(*operator_clients.feedback, user);
    }
    revoked_token_ = StackToken(*stack_, "robot", {kU1});
    absl::StatusOr<std::string> id = auth::UnverifiedTokenId(revoked_token_);
    ASSERT_TRUE(id.ok()) << id.status();
    std::ofstream(stack_->revocation_file(), std::ios::app) << *id << "\n";
    // Services re-read the list at most once a second: wait until each
    // refuses the token, so that every cell below sees the revocation.
    for (Service service :
         {Service::kScoring, Service::kPersonalization, Service::kFeedback}) {
      const absl::Time deadline = absl::Now() + absl::Seconds(10);
      while (CallAsRevoked(service).code() !=
                 absl::StatusCode::kUnauthenticated &&
             absl::Now() < deadline) {
        absl::SleepFor(absl::Milliseconds(50));
      }
      ASSERT_EQ(CallAsRevoked(service).code(),
                absl::StatusCode::kUnauthenticated);
    }
  }
  // Reflection accepts any valid token, so it tells a revoked one apart.
  static absl::Status CallAsRevoked(Service service) {
    return ReflectionClient(ChannelOf(Caller::kRevoked, service))
        .ListServices()
        .status();
  }
  static void TearDownTestSuite() {
    delete stack_;
    stack_ = nullptr;
  }

  // A token the stack's services will reject for the reason `caller`
  // names, or the token of its role.
  static std::string TokenOf(Caller caller) {
    switch (caller) {
      case Caller::kNoToken:
        return "";
      case Caller::kExpired:
        return StackToken(*stack_, "operator", {}, -60);
      case Caller::kRevoked:
        return revoked_token_;
      case Caller::kWrongSignature: {
        absl::StatusOr<auth::KeyPair> other = auth::GenerateKeyPair();
        EXPECT_TRUE(other.ok());
        auth::Principal principal;
        principal.subject = "impostor";
        principal.role = auth::Role::kOperator;
        absl::StatusOr<std::string> token =
            auth::IssueToken(other->private_pem, principal, absl::Hours(1));
        EXPECT_TRUE(token.ok());
        return token.ok() ? *token : "";
      }
      case Caller::kRobot:
        return StackToken(*stack_, "robot", {kU1});
      case Caller::kCaregiver:
        return StackToken(*stack_, "caregiver", {kU1});
      case Caller::kService:
        return StackToken(*stack_, "service");
      case Caller::kOperator:
        return StackToken(*stack_, "operator");
    }
    return "";
  }

  // A channel as that caller would open it: services present their own
  // client certificate; people present one only where the port requires
  // it (concept-scoring).
  static std::shared_ptr<grpc::Channel> ChannelOf(Caller caller,
                                                  Service service) {
    ChannelSecurityOptions options;
    options.tls_ca = stack_->ca_file();
    options.token = TokenOf(caller);
    const char* certificate = nullptr;
    if (caller == Caller::kService) {
      certificate =
          service == Service::kFeedback ? "personalization" : "feedback-ingest";
      if (service == Service::kScoring) certificate = "personalization";
    } else if (service == Service::kScoring) {
      certificate = "operator";
    }
    if (certificate != nullptr) {
      options.tls_client_cert = stack_->client_cert_file(certificate);
      options.tls_client_key = stack_->client_key_file(certificate);
    }
    if (caller == Caller::kService) {
      // A service's token names the service its certificate was issued to.
      absl::StatusOr<std::string> token =
          stack_->IssueToken("service", certificate, {});
      EXPECT_TRUE(token.ok()) << token.status();
      options.token = token.ok() ? *token : "";
    }
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        MakeServiceChannel(stack_->address(service), options);
    EXPECT_TRUE(channel.ok()) << channel.status();
    return channel.ok() ? *channel : nullptr;
  }

  static TaacoStack* stack_;
  static std::string revoked_token_;
};
TaacoStack* AccessMatrixTest::stack_ = nullptr;
std::string AccessMatrixTest::revoked_token_;

// The expected code class of one cell of the matrix.
enum class Expect { kUnauthenticated, kPermissionDenied, kAllowed };

Expect ExpectedOutcome(const Rpc& rpc, Caller caller, const std::string& user) {
  switch (caller) {
    case Caller::kNoToken:
    case Caller::kExpired:
    case Caller::kRevoked:
    case Caller::kWrongSignature:
      return Expect::kUnauthenticated;
    default:
      break;
  }
  if (!rpc.allowed.count(caller)) return Expect::kPermissionDenied;
  const bool limited_to_users =
      caller == Caller::kRobot || caller == Caller::kCaregiver;
  if (rpc.per_user && limited_to_users && user != kU1) {
    return Expect::kPermissionDenied;
  }
  return Expect::kAllowed;
}

TEST_F(AccessMatrixTest, EveryRpcByEveryCallerForEitherUserIsTheMatrixs) {
  int cells = 0;
  for (const Rpc& rpc : AllRpcs()) {
    for (Caller caller : kAllCallers) {
      std::shared_ptr<grpc::Channel> channel = ChannelOf(caller, rpc.service);
      ASSERT_NE(channel, nullptr);
      for (const std::string user : {kU1, kU2}) {
        const grpc::Status status = rpc.call(channel, user);
        const Expect expected = ExpectedOutcome(rpc, caller, user);
        const std::string cell = absl::StrCat(
            rpc.name, " by ", CallerName(caller), " for ", user, ": ",
            status.error_code(), " ", status.error_message());
        ++cells;
        switch (expected) {
          case Expect::kUnauthenticated:
            EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED)
                << cell;
            break;
          case Expect::kPermissionDenied:
            EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED)
                << cell;
            // Says nothing of the other user: not even the id asked for.
            EXPECT_FALSE(absl::StrContains(status.error_message(), kU2))
                << cell;
            break;
          case Expect::kAllowed:
            // The call got through to the handler: whatever it answers
            // (NOT_FOUND for a missing record, say), it is not refused and
            // it reached the service.
            EXPECT_NE(status.error_code(), grpc::StatusCode::UNAUTHENTICATED)
                << cell;
            EXPECT_NE(status.error_code(), grpc::StatusCode::PERMISSION_DENIED)
                << cell;
            EXPECT_NE(status.error_code(), grpc::StatusCode::UNAVAILABLE)
                << cell;
            break;
        }
      }
    }
  }
  EXPECT_EQ(cells, 32 * 8 * 2);
}

// Allowed calls do what they say: the caregiver's feedback is stored and
// the robot for the same user reads that user's model state.
TEST_F(AccessMatrixTest, AllowedCallsSucceed) {
  testing::Clients operator_clients(*stack_);
  testing::GiveSmallVocabulary(*operator_clients.feedback, kU1);
  std::shared_ptr<grpc::Channel> caregiver =
      ChannelOf(Caller::kCaregiver, Service::kFeedback);
  v1::FeedbackIngest::Stub feedback(caregiver);
  v1::SubmitFeedbackResponse submitted;
  ASSERT_TRUE(testing::Submit(feedback,
                              testing::SmallTask(kU1, 7, v1::ADAPTATION_DO_NOW),
                              &submitted)
                  .ok());
  grpc::ClientContext context;
  v1::GetFeedbackRequest get;
  get.set_user_id(kU1);
  get.set_feedback_id(submitted.feedback_id());
  v1::Feedback record;
  EXPECT_TRUE(feedback.GetFeedback(&context, get, &record).ok());
  EXPECT_EQ(record.feedback_id(), submitted.feedback_id());

  v1::Personalization::Stub robot(
      ChannelOf(Caller::kRobot, Service::kPersonalization));
  grpc::ClientContext info_context;
  v1::GetModelInfoRequest info_request;
  info_request.set_user_id(kU1);
  v1::ModelInfo info;
  const grpc::Status status =
      robot.GetModelInfo(&info_context, info_request, &info);
  EXPECT_TRUE(status.ok()) << status.error_message();
}

// Health answers anyone (probes carry no token); reflection needs a valid
// token of any role.
TEST_F(AccessMatrixTest, HealthIsPublicAndReflectionNeedsAToken) {
  for (Service service :
       {Service::kScoring, Service::kPersonalization, Service::kFeedback}) {
    auto health =
        grpc::health::v1::Health::NewStub(ChannelOf(Caller::kNoToken, service));
    grpc::ClientContext context;
    context.set_deadline(In(10));
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status status = health->Check(
        &context, grpc::health::v1::HealthCheckRequest(), &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.status(),
              grpc::health::v1::HealthCheckResponse::SERVING);

    absl::StatusOr<std::vector<std::string>> anonymous =
        ReflectionClient(ChannelOf(Caller::kNoToken, service)).ListServices();
    EXPECT_EQ(anonymous.status().code(), absl::StatusCode::kUnauthenticated)
        << anonymous.status();
    absl::StatusOr<std::vector<std::string>> robot =
        ReflectionClient(ChannelOf(Caller::kRobot, service)).ListServices();
    EXPECT_TRUE(robot.ok()) << robot.status();
  }
}

// A plaintext client gets nowhere on a TLS port, nor does a client that
// trusts another CA; concept-scoring requires a client certificate.
TEST_F(AccessMatrixTest, TransportRefusesPlaintextForeignCaAndNoCertificate) {
  const std::string operator_token = StackToken(*stack_, "operator");
  auto get_stats = [&](std::shared_ptr<grpc::Channel> channel) {
    v1::ConceptScoring::Stub stub(channel);
    grpc::ClientContext context;
    context.set_deadline(In(10));
    v1::GetStatsResponse response;
    return stub.GetStats(&context, v1::GetStatsRequest(), &response);
  };
  auto list_feedback = [&](std::shared_ptr<grpc::Channel> channel) {
    v1::FeedbackIngest::Stub stub(channel);
    grpc::ClientContext context;
    context.set_deadline(In(10));
    context.AddMetadata("authorization", "Bearer " + operator_token);
    v1::ListFeedbackRequest request;
    request.set_user_id(kU1);
    v1::ListFeedbackResponse response;
    return stub.ListFeedback(&context, request, &response);
  };
  // Plaintext against TLS (the token would be sent in the clear; the
  // server never reads it).
  EXPECT_EQ(
      list_feedback(grpc::CreateChannel(stack_->address(Service::kFeedback),
                                        grpc::InsecureChannelCredentials()))
          .error_code(),
      grpc::StatusCode::UNAVAILABLE);
  // A client that trusts another CA refuses the server's certificate.
  const std::string other = ::testing::TempDir() + "/other-ca";
  const testing::CommandOutcome made = testing::RunCommand(
      absl::StrCat("bash ", TAACO_SOURCE_DIR, "/scripts/dev-certs ", other));
  ASSERT_EQ(made.exit_status, 0) << made.output;
  ChannelSecurityOptions foreign;
  foreign.tls_ca = other + "/ca.pem";
  foreign.token = operator_token;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> foreign_channel =
      MakeServiceChannel(stack_->address(Service::kFeedback), foreign);
  ASSERT_TRUE(foreign_channel.ok());
  EXPECT_EQ(list_feedback(*foreign_channel).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  // The right CA and a token but no certificate: concept-scoring refuses
  // the handshake; with the operator's certificate it answers.
  ChannelSecurityOptions no_certificate;
  no_certificate.tls_ca = stack_->ca_file();
  no_certificate.token = operator_token;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> bare =
      MakeServiceChannel(stack_->address(Service::kScoring), no_certificate);
  ASSERT_TRUE(bare.ok());
  EXPECT_EQ(get_stats(*bare).error_code(), grpc::StatusCode::UNAVAILABLE);
  // A certificate from another CA is refused too.
  ChannelSecurityOptions foreign_certificate = no_certificate;
  foreign_certificate.tls_client_cert = other + "/operator.pem";
  foreign_certificate.tls_client_key = other + "/operator.key";
  absl::StatusOr<std::shared_ptr<grpc::Channel>> impostor = MakeServiceChannel(
      stack_->address(Service::kScoring), foreign_certificate);
  ASSERT_TRUE(impostor.ok());
  EXPECT_EQ(get_stats(*impostor).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_TRUE(get_stats(ChannelOf(Caller::kOperator, Service::kScoring)).ok());
}

// A service token is worth nothing without the service's certificate, so
// that a leaked token file alone opens no inter-service method.
TEST_F(AccessMatrixTest, AServiceTokenNeedsTheServicesCertificate) {
  ChannelSecurityOptions options;
  options.tls_ca = stack_->ca_file();
  options.token = StackToken(*stack_, "service");
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      MakeServiceChannel(stack_->address(Service::kFeedback), options);
  ASSERT_TRUE(channel.ok());
  v1::FeedbackIngest::Stub stub(*channel);
  grpc::ClientContext context;
  v1::ListFeedbackRequest request;
  request.set_user_id(kU1);
  v1::ListFeedbackResponse response;
  const grpc::Status status = stub.ListFeedback(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED)
      << status.error_message();
}

// A service token works only with the certificate issued to the service it
// names: every service token against every client certificate of the
// deployment, on a port that asks for certificates optionally
// (feedback-ingest) and on one that requires them (concept-scoring).
TEST_F(AccessMatrixTest, AServiceTokenWorksOnlyWithItsOwnServicesCertificate) {
  const std::vector<std::string> certificates = {
      "concept-scoring", "personalization", "feedback-ingest", "operator"};
  for (const std::string subject :
       {"concept-scoring", "personalization", "feedback-ingest"}) {
    absl::StatusOr<std::string> token =
        stack_->IssueToken("service", subject, {});
    ASSERT_TRUE(token.ok()) << token.status();
    for (const std::string& certificate : certificates) {
      ChannelSecurityOptions options;
      options.tls_ca = stack_->ca_file();
      options.token = *token;
      options.tls_client_cert = stack_->client_cert_file(certificate);
      options.tls_client_key = stack_->client_key_file(certificate);
      const bool own = certificate == subject;
      {
        absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
            MakeServiceChannel(stack_->address(Service::kFeedback), options);
        ASSERT_TRUE(channel.ok());
        v1::FeedbackIngest::Stub stub(*channel);
        grpc::ClientContext context;
        context.set_deadline(In(10));
        v1::ListFeedbackRequest request;
        request.set_user_id(kU1);
        v1::ListFeedbackResponse response;
        const grpc::Status status =
            stub.ListFeedback(&context, request, &response);
        EXPECT_EQ(
            status.error_code(),
            own ? grpc::StatusCode::OK : grpc::StatusCode::PERMISSION_DENIED)
            << subject << " token, " << certificate
            << " certificate: " << status.error_message();
        if (!own) {
          EXPECT_TRUE(absl::StrContains(status.error_message(), certificate))
              << status.error_message();
        }
      }
      {
        absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
            MakeServiceChannel(stack_->address(Service::kScoring), options);
        ASSERT_TRUE(channel.ok());
        v1::ConceptScoring::Stub stub(*channel);
        grpc::ClientContext context;
        context.set_deadline(In(10));
        v1::EmbedRequest request;
        request.add_texts("is sharp");
        v1::EmbedResponse response;
        const grpc::Status status = stub.Embed(&context, request, &response);
        EXPECT_EQ(
            status.error_code(),
            own ? grpc::StatusCode::OK : grpc::StatusCode::PERMISSION_DENIED)
            << subject << " token, " << certificate
            << " certificate: " << status.error_message();
      }
    }
  }
}

// Revoking a token (appending its id to --auth_revoked) shuts it out
// within seconds, without a restart.
TEST_F(AccessMatrixTest, ARevokedTokenIsRefusedWithinSeconds) {
  const std::string token = StackToken(*stack_, "caregiver", {kU1});
  ChannelSecurityOptions options;
  options.tls_ca = stack_->ca_file();
  options.token = token;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      MakeServiceChannel(stack_->address(Service::kFeedback), options);
  ASSERT_TRUE(channel.ok());
  v1::FeedbackIngest::Stub stub(*channel);
  auto list = [&] {
    grpc::ClientContext context;
    context.set_deadline(In(10));
    v1::ListFeedbackRequest request;
    request.set_user_id(kU1);
    v1::ListFeedbackResponse response;
    return stub.ListFeedback(&context, request, &response);
  };
  ASSERT_TRUE(list().ok());
  absl::StatusOr<std::string> id = auth::UnverifiedTokenId(token);
  ASSERT_TRUE(id.ok());
  std::ofstream(stack_->revocation_file(), std::ios::app) << *id << "\n";
  const absl::Time revoked_at = absl::Now();
  grpc::Status status = list();
  while (status.ok() && absl::Now() - revoked_at < absl::Seconds(10)) {
    absl::SleepFor(absl::Milliseconds(100));
    status = list();
  }
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_LT(absl::Now() - revoked_at, absl::Seconds(3));
}

// Unsafe listening set-ups stop the service at start-up with the reason.
TEST(ListeningSecurityTest, NonLoopbackWithoutTlsAndTokensRefusesToStart) {
  const std::string binary =
      std::string(std::getenv("TAACO_BIN_DIR")) + "/taaco-feedback-ingest";
  const std::string db = " --db=" + ::testing::TempDir() + "/listen.db";
  const testing::CommandOutcome open =
      testing::RunCommand(binary + " --listen=0.0.0.0:0" + db);
  EXPECT_EQ(open.exit_status, 1) << open.output;
  for (const char* flag :
       {"--tls_cert", "--tls_key", "--auth_public_key", "--allow_insecure"}) {
    EXPECT_TRUE(absl::StrContains(open.output, flag)) << open.output;
  }
  // Tokens over plaintext would travel in the clear, even on loopback.
  const testing::CommandOutcome tokens_in_clear =
      testing::RunCommand(binary + " --listen=127.0.0.1:0" + db +
                          " --auth_public_key=/nonexistent/public.pem");
  EXPECT_EQ(tokens_in_clear.exit_status, 1) << tokens_in_clear.output;
  EXPECT_TRUE(absl::StrContains(tokens_in_clear.output, "--tls_cert"))
      << tokens_in_clear.output;

  // --allow_insecure is the explicit way out: the service starts.
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> insecure =
      testing::ServiceProcess::Start("taaco-feedback-ingest",
                                     {"--allow_insecure"}, "0.0.0.0:0");
  ASSERT_TRUE(insecure.ok()) << insecure.status();
  EXPECT_EQ((*insecure)->Stop(), 0);
}

}  // namespace
}  // namespace taaco
