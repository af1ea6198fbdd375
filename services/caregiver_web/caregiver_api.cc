#include "services/caregiver_web/caregiver_api.h"

#include <utility>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/auth/token_verifier.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/client_context.h"
#include "nlohmann/json.hpp"

namespace taaco {
namespace {

// Tokens are three base64url parts joined by dots; anything else (a space,
// a control character) would be refused by gRPC's metadata check with a
// less useful error, or could forge another header.
bool LooksLikeToken(absl::string_view token) {
  if (token.empty() || token.size() > auth::TokenVerifier::kMaxTokenBytes) {
    return false;
  }
  for (char c : token) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '-' &&
        c != '_' && c != '.' && c != '=') {
      return false;
    }
  }
  return true;
}

// Browsers and proxies know HTTP codes; the gRPC code travels in the body.
int HttpStatusOf(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return 200;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE:
      return 400;
    case grpc::StatusCode::UNAUTHENTICATED:
      return 401;
    case grpc::StatusCode::PERMISSION_DENIED:
      return 403;
    case grpc::StatusCode::NOT_FOUND:
      return 404;
    case grpc::StatusCode::ALREADY_EXISTS:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::FAILED_PRECONDITION:
      return 409;
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return 429;
    case grpc::StatusCode::UNIMPLEMENTED:
      return 501;
    case grpc::StatusCode::UNAVAILABLE:
      return 503;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return 504;
    default:
      return 500;
  }
}

// The request field an error message starts with ("task.objects[2]: ..."),
// or empty if it starts with something else.
absl::string_view FieldOf(absl::string_view message) {
  const size_t colon = message.find(": ");
  if (colon == absl::string_view::npos || colon == 0) return {};
  const absl::string_view field = message.substr(0, colon);
  for (char c : field) {
    if (!absl::ascii_islower(static_cast<unsigned char>(c)) &&
        !absl::ascii_isdigit(static_cast<unsigned char>(c)) && c != '_' &&
        c != '.' && c != '[' && c != ']') {
      return {};
    }
  }
  return field;
}

CaregiverApi::Reply ErrorReply(grpc::StatusCode code,
                               absl::string_view message) {
  return {
      HttpStatusOf(code),
      ErrorJson(absl::StatusCodeToString(static_cast<absl::StatusCode>(code)),
                message)};
}

// The services' own words for what the caller can act on; transport
// failures are named without the internal addresses they mention.
CaregiverApi::Reply ErrorReply(const grpc::Status& status) {
  switch (status.error_code()) {
    case grpc::StatusCode::UNAVAILABLE:
      return ErrorReply(status.error_code(), "the services are unavailable");
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return ErrorReply(status.error_code(),
                        "the services did not answer in time");
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::DATA_LOSS:
      return ErrorReply(grpc::StatusCode::INTERNAL,
                        "the services failed to answer");
    default:
      return ErrorReply(status.error_code(), status.error_message());
  }
}

}  // namespace

std::string ErrorJson(absl::string_view code, absl::string_view message) {
  nlohmann::json error = {{"code", code}, {"message", message}};
  const absl::string_view field = FieldOf(message);
  if (!field.empty()) error["field"] = field;
  // Replacement characters rather than an exception for bytes that are not
  // UTF-8 (a service repeating part of a hostile request).
  return nlohmann::json{{"error", error}}.dump(
      -1, ' ', false, nlohmann::json::error_handler_t::replace);
}

template <typename Stub, typename Request, typename Response>
void CaregiverApi::AddRoute(std::string name, Stub* stub,
                            grpc::Status (Stub::*call)(grpc::ClientContext*,
                                                       const Request&,
                                                       Response*)) {
  routes_.emplace(
      std::move(name),
      [this, stub, call](absl::string_view bearer_token,
                         absl::string_view body) -> Reply {
        Request request;
        google::protobuf::util::JsonParseOptions parse;
        parse.ignore_unknown_fields = false;
        const auto parsed = google::protobuf::util::JsonStringToMessage(
            std::string(body.empty() ? "{}" : body), &request, parse);
        if (!parsed.ok()) {
          return ErrorReply(
              grpc::StatusCode::INVALID_ARGUMENT,
              absl::StrCat("request: not a ", Request::descriptor()->name(),
                           " in JSON (", std::string(parsed.message()), ")"));
        }
        grpc::ClientContext context;
        context.set_deadline(absl::ToChronoTime(absl::Now() + deadline_));
        // As metadata rather than call credentials, which gRPC refuses on
        // the plaintext loopback channels of a development set-up.
        context.AddMetadata("authorization",
                            absl::StrCat("Bearer ", bearer_token));
        Response response;
        const grpc::Status status = (stub->*call)(&context, request, &response);
        if (!status.ok()) return ErrorReply(status);
        google::protobuf::util::JsonPrintOptions print;
        // Defaults are printed so that the page sees every field (false, 0 and
        // the UNSPECIFIED enum values included).
        print.always_print_primitive_fields = true;
        Reply reply;
        if (!google::protobuf::util::MessageToJsonString(response, &reply.json,
                                                         print)
                 .ok()) {
          return ErrorReply(grpc::StatusCode::INTERNAL,
                            "the answer could not be written as JSON");
        }
        return reply;
      });
}

CaregiverApi::CaregiverApi(std::shared_ptr<grpc::Channel> personalization,
                           std::shared_ptr<grpc::Channel> feedback,
                           absl::Duration deadline)
    : deadline_(deadline),
      personalization_(v1::Personalization::NewStub(personalization)),
      feedback_(v1::FeedbackIngest::NewStub(feedback)) {
  using P = v1::Personalization::Stub;
  using F = v1::FeedbackIngest::Stub;
  P* p = personalization_.get();
  F* f = feedback_.get();
  AddRoute("Personalization/Predict", p, &P::Predict);
  AddRoute("Personalization/GetModelInfo", p, &P::GetModelInfo);
  AddRoute("Personalization/RollbackModel", p, &P::RollbackModel);
  AddRoute("Personalization/UnpinModel", p, &P::UnpinModel);
  AddRoute("Personalization/ListDecisions", p, &P::ListDecisions);
  AddRoute("Personalization/GetDecision", p, &P::GetDecision);
  AddRoute("Personalization/SuggestQuestions", p, &P::SuggestQuestions);
  AddRoute("FeedbackIngest/SubmitFeedback", f, &F::SubmitFeedback);
  AddRoute("FeedbackIngest/ListFeedback", f, &F::ListFeedback);
  AddRoute("FeedbackIngest/GetFeedback", f, &F::GetFeedback);
  AddRoute("FeedbackIngest/DeleteFeedback", f, &F::DeleteFeedback);
  AddRoute("FeedbackIngest/CorrectDecision", f, &F::CorrectDecision);
  AddRoute("FeedbackIngest/AddConcept", f, &F::AddConcept);
  AddRoute("FeedbackIngest/GetVocabulary", f, &F::GetVocabulary);
  AddRoute("FeedbackIngest/SetPriorConsent", f, &F::SetPriorConsent);
  AddRoute("FeedbackIngest/GetPriorConsent", f, &F::GetPriorConsent);
}

bool CaregiverApi::Forwards(absl::string_view method) const {
  return routes_.contains(method);
}

CaregiverApi::Reply CaregiverApi::Handle(absl::string_view method,
                                         absl::string_view bearer_token,
                                         absl::string_view body) const {
  const auto route = routes_.find(method);
  if (route == routes_.end()) {
    return ErrorReply(grpc::StatusCode::NOT_FOUND,
                      "no such method in the caregiver API");
  }
  if (!LooksLikeToken(bearer_token)) {
    return ErrorReply(grpc::StatusCode::UNAUTHENTICATED,
                      "sign in with the token your operator gave you");
  }
  return route->second(bearer_token, body);
}

}  // namespace taaco
