#ifndef TAACO_SERVICES_CAREGIVER_WEB_WEB_SERVER_H_
#define TAACO_SERVICES_CAREGIVER_WEB_WEB_SERVER_H_

#include <cstddef>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/caregiver_web/caregiver_api.h"

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace taaco {

struct WebServerOptions {
  std::string listen = "127.0.0.1:8443";  // HOST:PORT; port 0 picks one
  // PEM certificate chain and key; both empty serves plain HTTP, which is
  // refused beyond loopback (tokens would travel in the clear).
  std::string tls_cert;
  std::string tls_key;
  // Connections served at once (each holds a thread while it is open, idle
  // keep-alive included).
  int threads = 32;
  // How long a request may take to arrive, and an idle connection stay.
  absl::Duration request_timeout = absl::Seconds(10);
  absl::Duration keep_alive = absl::Seconds(2);
  // Largest request body: a SubmitFeedback at the services' limit of a
  // stored record (256 kB) is well under it in JSON.
  size_t max_request_bytes = size_t{1} << 20;
};

// The caregiver app over HTTP(S), on cpp-httplib: the page and its script and
// style (StaticAsset) at GET, the JSON API (CaregiverApi) at
// POST /api/v1/<Service>/<Method>, and GET /healthz. Every response carries
// a strict Content-Security-Policy (scripts and styles only from the app
// itself, nothing inline) and the other headers of a page that shows
// private data; API calls need an Authorization: Bearer header and a JSON
// body (no cookies are ever read, so no other site can make a call on a
// caregiver's behalf).
class CaregiverWebServer {
 public:
  // Serving once it returns; `api` must outlive the server.
  static absl::StatusOr<std::unique_ptr<CaregiverWebServer>> Start(
      const WebServerOptions& options, const CaregiverApi* api);
  ~CaregiverWebServer();
  CaregiverWebServer(const CaregiverWebServer&) = delete;
  CaregiverWebServer& operator=(const CaregiverWebServer&) = delete;

  int port() const { return port_; }
  bool tls() const { return tls_; }

  // The Content-Security-Policy every response carries.
  static const char kContentSecurityPolicy[];

 private:
  CaregiverWebServer(const WebServerOptions& options, const CaregiverApi* api);
  void ServeApi(const httplib::Request& request,
                httplib::Response& response) const;
  void AddSecurityHeaders(httplib::Response& response) const;

  const WebServerOptions options_;
  const CaregiverApi* const api_;
  std::unique_ptr<httplib::Server> server_;
  std::thread listener_;
  int port_ = 0;
  bool tls_ = false;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CAREGIVER_WEB_WEB_SERVER_H_
