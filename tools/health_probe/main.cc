// taaco-health-probe: exits 0 iff a server's standard health service says
// SERVING (for docker-compose and Kubernetes health checks and scripts).
// Health needs no token; a TLS port needs --tls_ca, one requiring client
// certificates also --tls_client_cert and --tls_client_key.
//   taaco-health-probe [--tls_ca=ca.pem] 127.0.0.1:50051
//   [taaco.v1.ConceptScoring]
// An http:// or https:// URL (the caregiver app's /healthz) is fetched
// instead: healthy iff it answers 200.
//   taaco-health-probe --tls_ca=ca.pem https://127.0.0.1:8443/healthz
#include <curl/curl.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/flags/parse.h"
#include "absl/strings/match.h"
#include "common/client/channel_security.h"
#include "common/client/client_tls_flags.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"

namespace {

size_t DiscardBody(char*, size_t size, size_t count, void*) {
  return size * count;
}

// 0 iff `url` answers 200 within 3 s; the server is verified against
// `ca_file` if one is given, else against the system's CAs.
int ProbeUrl(const std::string& url, const std::string& ca_file) {
  CURL* curl = curl_easy_init();
  if (curl == nullptr) return 2;
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, 3000L);
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, &DiscardBody);
  if (!ca_file.empty()) curl_easy_setopt(curl, CURLOPT_CAINFO, ca_file.c_str());
  const CURLcode result = curl_easy_perform(curl);
  long code = 0;
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &code);
  curl_easy_cleanup(curl);
  if (result != CURLE_OK) {
    std::fprintf(stderr, "%s: %s\n", url.c_str(), curl_easy_strerror(result));
    return 1;
  }
  std::printf("%s\n", code == 200 ? "SERVING" : "NOT_SERVING");
  return code == 200 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  if (args.size() < 2) {
    std::fprintf(stderr,
                 "usage: %s [--tls_ca=PEM ...] ADDRESS [SERVICE] | URL\n",
                 args[0]);
    return 2;
  }
  if (absl::StartsWith(args[1], "http://") ||
      absl::StartsWith(args[1], "https://")) {
    return ProbeUrl(args[1], taaco::ClientTlsFromFlags().tls_ca);
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      taaco::MakeServiceChannel(args[1], taaco::ClientTlsFromFlags());
  if (!channel.ok()) {
    std::fprintf(stderr, "%s\n", channel.status().ToString().c_str());
    return 2;
  }
  auto stub = grpc::health::v1::Health::NewStub(*channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::seconds(3));
  grpc::health::v1::HealthCheckRequest request;
  if (args.size() >= 3) request.set_service(args[2]);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    std::fprintf(stderr, "%s: %s\n", args[1], status.error_message().c_str());
    return 1;
  }
  const bool serving =
      response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
  std::printf("%s\n", serving ? "SERVING" : "NOT_SERVING");
  return serving ? 0 : 1;
}
