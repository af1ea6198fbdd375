#ifndef TAACO_COMMON_CLIENT_CHANNEL_SECURITY_H_
#define TAACO_COMMON_CLIENT_CHANNEL_SECURITY_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/channel.h"
#include "grpcpp/security/credentials.h"

namespace taaco {

// How a client (a service calling another, or a tool) reaches a service.
// Files are PEM; all empty means plaintext without a token.
struct ChannelSecurityOptions {
  std::string tls_ca;           // verifies the server; set = TLS
  std::string tls_client_cert;  // presented to servers requiring mutual TLS
  std::string tls_client_key;
  std::string token;       // a bearer token, or
  std::string token_file;  // a file holding one (read again on change)
};

// The channel credentials of `options`. INVALID_ARGUMENT naming the flag
// for an unreadable file, a certificate without its key, or a token
// without TLS (it would travel in the clear; gRPC refuses such calls).
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>>
MakeChannelCredentials(const ChannelSecurityOptions& options);

// A channel to a TAACo service that accepts and sends messages up to
// limits::kMessageBytes like the servers do, so that whatever one service
// accepted another can always read back (a user's feedback never becomes
// unreadable to the trainer).
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeServiceChannel(
    const std::string& address, const ChannelSecurityOptions& options);

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_CHANNEL_SECURITY_H_
