#include "common/client/channel_security.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/api/limits.h"
#include "common/client/bearer_token_credentials.h"
#include "common/client/pem_file.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/support/channel_arguments.h"

namespace taaco {
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>>
MakeChannelCredentials(const ChannelSecurityOptions& options) {
  const bool has_token = !options.token.empty() || !options.token_file.empty();
  if (options.tls_ca.empty()) {
    if (!options.tls_client_cert.empty() || !options.tls_client_key.empty()) {
      return absl::InvalidArgumentError(
          "--tls_client_cert/--tls_client_key need --tls_ca");
    }
    if (has_token) {
      return absl::InvalidArgumentError(
          "a token needs TLS (--tls_ca): it must not travel in the clear");
    }
    return grpc::InsecureChannelCredentials();
  }
  if (options.tls_client_cert.empty() != options.tls_client_key.empty()) {
    return absl::InvalidArgumentError(
        "--tls_client_cert and --tls_client_key go together");
  }
  grpc::SslCredentialsOptions ssl;
  absl::StatusOr<std::string> ca = ReadPemFile(options.tls_ca, "tls_ca");
  if (!ca.ok()) return ca.status();
  ssl.pem_root_certs = *std::move(ca);
  if (!options.tls_client_cert.empty()) {
    absl::StatusOr<std::string> cert =
        ReadPemFile(options.tls_client_cert, "tls_client_cert");
    if (!cert.ok()) return cert.status();
    absl::StatusOr<std::string> key =
        ReadPemFile(options.tls_client_key, "tls_client_key");
    if (!key.ok()) return key.status();
    ssl.pem_cert_chain = *std::move(cert);
    ssl.pem_private_key = *std::move(key);
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials =
      grpc::SslCredentials(ssl);
  if (!has_token) return credentials;
  std::shared_ptr<grpc::CallCredentials> token;
  if (!options.token_file.empty()) {
    absl::StatusOr<std::shared_ptr<grpc::CallCredentials>> from_file =
        BearerTokenFileCredentials(options.token_file);
    if (!from_file.ok()) return from_file.status();
    token = *std::move(from_file);
  } else {
    token = BearerTokenCredentials(options.token);
  }
  return grpc::CompositeChannelCredentials(credentials, token);
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeServiceChannel(
    const std::string& address, const ChannelSecurityOptions& options) {
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      MakeChannelCredentials(options);
  if (!credentials.ok()) return credentials.status();
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(static_cast<int>(limits::kMessageBytes));
  arguments.SetMaxSendMessageSize(static_cast<int>(limits::kMessageBytes));
  // "dns:///NAME:PORT" (a Kubernetes headless Service) or
  // "ipv4:HOST:PORT,HOST:PORT" names replicas: calls are spread over every
  // address that answers. A plain address keeps pick_first, which
  // reconnects at once to a restarted server.
  if (absl::StartsWith(address, "dns:///") ||
      absl::StartsWith(address, "ipv4:") ||
      absl::StartsWith(address, "ipv6:")) {
    arguments.SetLoadBalancingPolicyName("round_robin");
  }
  return grpc::CreateCustomChannel(address, *credentials, arguments);
}

}  // namespace taaco
