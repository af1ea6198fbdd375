// taaco-caregiver-web: the caregiver app (a page, its script and a JSON API
// forwarded to personalization and feedback-ingest with the caregiver's own
// token).
#include <memory>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "common/client/channel_security.h"
#include "common/server/termination_signal.h"
#include "common/util/loopback_address.h"
#include "common/util/port_file.h"
#include "common/util/structured_log.h"
#include "services/caregiver_web/caregiver_api.h"
#include "services/caregiver_web/web_server.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:8443",
          "HOST:PORT to serve the app on; port 0 picks a free port");
ABSL_FLAG(std::string, port_file, "",
          "If set, the bound port is written here once serving");
ABSL_FLAG(std::string, tls_cert, "",
          "PEM certificate chain to serve HTTPS with (needs --tls_key); "
          "without, only loopback is served");
ABSL_FLAG(std::string, tls_key, "", "PEM private key of --tls_cert");
ABSL_FLAG(std::string, personalization_addr, "127.0.0.1:50052",
          "personalization service address");
ABSL_FLAG(std::string, feedback_addr, "127.0.0.1:50053",
          "feedback-ingest service address");
ABSL_FLAG(std::string, tls_ca, "",
          "PEM CA that verifies the services' certificates (TLS to them); "
          "required unless both run plaintext on loopback");
ABSL_FLAG(int, http_threads, 32,
          "Connections served at once (one thread each, idle ones "
          "included)");
ABSL_FLAG(absl::Duration, call_deadline, absl::Seconds(30),
          "How long a forwarded call may take");

namespace {

int Fail(const std::string& event, const absl::Status& status) {
  taaco::Log(taaco::LogLevel::kError, event,
             {{"error", std::string(status.message())}});
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  taaco::BlockTerminationSignals();
  absl::ParseCommandLine(argc, argv);
  const std::string personalization_addr =
      absl::GetFlag(FLAGS_personalization_addr);
  const std::string feedback_addr = absl::GetFlag(FLAGS_feedback_addr);
  taaco::ChannelSecurityOptions to_services;
  // No client certificate and no token of its own: every call carries the
  // signed-in caregiver's token and nothing else.
  to_services.tls_ca = absl::GetFlag(FLAGS_tls_ca);
  if (to_services.tls_ca.empty() &&
      !(taaco::IsLoopbackAddress(personalization_addr) &&
        taaco::IsLoopbackAddress(feedback_addr))) {
    return Fail("start_failed",
                absl::FailedPreconditionError(
                    "--tls_ca is needed to reach services beyond loopback: "
                    "tokens would travel in the clear"));
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> personalization =
      taaco::MakeServiceChannel(personalization_addr, to_services);
  if (!personalization.ok()) {
    return Fail("start_failed", personalization.status());
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> feedback =
      taaco::MakeServiceChannel(feedback_addr, to_services);
  if (!feedback.ok()) return Fail("start_failed", feedback.status());
  const taaco::CaregiverApi api(*personalization, *feedback,
                                absl::GetFlag(FLAGS_call_deadline));

  taaco::WebServerOptions options;
  options.listen = absl::GetFlag(FLAGS_listen);
  options.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  options.tls_key = absl::GetFlag(FLAGS_tls_key);
  options.threads = absl::GetFlag(FLAGS_http_threads);
  absl::StatusOr<std::unique_ptr<taaco::CaregiverWebServer>> server =
      taaco::CaregiverWebServer::Start(options, &api);
  if (!server.ok()) return Fail("start_failed", server.status());
  const std::string port_file = absl::GetFlag(FLAGS_port_file);
  if (!port_file.empty()) {
    const absl::Status written =
        taaco::WritePortFile(port_file, (*server)->port());
    if (!written.ok()) return Fail("start_failed", written);
  }
  taaco::Log(
      (*server)->tls() ? taaco::LogLevel::kInfo : taaco::LogLevel::kWarning,
      "listening",
      {{"service", "caregiver-web"},
       {"address", options.listen},
       {"port", absl::StrCat((*server)->port())},
       {"security", (*server)->tls() ? "tls" : "plaintext"},
       {"services_tls", to_services.tls_ca.empty() ? "no" : "yes"}});
  const int signal = taaco::WaitForTerminationSignal();
  taaco::Log(taaco::LogLevel::kInfo, "stopping",
             {{"signal", absl::StrCat(signal)}});
  server->reset();
  return 0;
}
