// The TLS flags every client binary has (services and tools alike).
#include "common/client/client_tls_flags.h"

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, tls_ca, "",
          "PEM CA that verifies the servers called (set: calls use TLS)");
ABSL_FLAG(std::string, tls_client_cert, "",
          "PEM client certificate for servers requiring mutual TLS");
ABSL_FLAG(std::string, tls_client_key, "", "PEM key of --tls_client_cert");

namespace taaco {

ChannelSecurityOptions ClientTlsFromFlags() {
  ChannelSecurityOptions options;
  options.tls_ca = absl::GetFlag(FLAGS_tls_ca);
  options.tls_client_cert = absl::GetFlag(FLAGS_tls_client_cert);
  options.tls_client_key = absl::GetFlag(FLAGS_tls_client_key);
  return options;
}

}  // namespace taaco
