// taaco-health-probe: exits 0 iff a server's standard health service says
// SERVING (for docker-compose and Kubernetes health checks and scripts).
// Health needs no token; a TLS port needs --tls_ca, one requiring client
// certificates also --tls_client_cert and --tls_client_key.
//   taaco-health-probe [--tls_ca=ca.pem] 127.0.0.1:50051
//   [taaco.v1.ConceptScoring]
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/flags/parse.h"
#include "common/client/channel_security.h"
#include "common/client/client_tls_flags.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"

int main(int argc, char** argv) {
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  if (args.size() < 2) {
    std::fprintf(stderr, "usage: %s [--tls_ca=PEM ...] ADDRESS [SERVICE]\n",
                 args[0]);
    return 2;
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
