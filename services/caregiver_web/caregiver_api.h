#ifndef TAACO_SERVICES_CAREGIVER_WEB_CAREGIVER_API_H_
#define TAACO_SERVICES_CAREGIVER_WEB_CAREGIVER_API_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

namespace taaco {

// The caregiver app's JSON API: POST /api/v1/<Service>/<Method> with the
// request message in protobuf's JSON mapping is forwarded over gRPC to
// personalization or feedback-ingest, with the caller's bearer token as
// the call's only credential, and the response message (or the error)
// comes back as JSON. The app has no identity of its own that could read
// data: what a token may do is decided by the services.
//
// Only the methods a caregiver's app needs are forwarded (Forwards);
// anything else is NOT_FOUND. Thread-safe.
class CaregiverApi {
 public:
  struct Reply {
    int http_status = 200;
    std::string json;  // the response message, or {"error": {...}}
  };

  // Channels carry no token; calls time out after `deadline`.
  CaregiverApi(std::shared_ptr<grpc::Channel> personalization,
               std::shared_ptr<grpc::Channel> feedback,
               absl::Duration deadline = absl::Seconds(30));

  // `method` is "Personalization/Predict" or the like; `bearer_token` the
  // token of the Authorization header (without "Bearer "); `body` the JSON
  // request. Errors carry the gRPC code's name, the services' message
  // and, for INVALID_ARGUMENT, the request field it names (as the message
  // names it: "preferences[0].conditions[1]").
  Reply Handle(absl::string_view method, absl::string_view bearer_token,
               absl::string_view body) const;

  // Whether Handle forwards `method` ("Personalization/Predict", ...).
  bool Forwards(absl::string_view method) const;

 private:
  using Route = std::function<Reply(absl::string_view bearer_token,
                                    absl::string_view body)>;
  template <typename Stub, typename Request, typename Response>
  void AddRoute(std::string name, Stub* stub,
                grpc::Status (Stub::*call)(grpc::ClientContext*, const Request&,
                                           Response*));

  const absl::Duration deadline_;
  std::unique_ptr<v1::Personalization::Stub> personalization_;
  std::unique_ptr<v1::FeedbackIngest::Stub> feedback_;
  absl::flat_hash_map<std::string, Route> routes_;
};

// The JSON error body: {"error": {"code": "...", "message": "...",
// "field": "..."}} (field only when the message names one).
std::string ErrorJson(absl::string_view code, absl::string_view message);

}  // namespace taaco

#endif  // TAACO_SERVICES_CAREGIVER_WEB_CAREGIVER_API_H_
