#include "common/server/server_security.h"

#include <openssl/pem.h>
#include <openssl/x509.h>

#include <memory>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/client/pem_file.h"
#include "common/server/token_auth_processor.h"
#include "common/util/loopback_address.h"
#include "grpcpp/security/server_credentials.h"

ABSL_FLAG(std::string, tls_cert, "",
          "PEM certificate chain to serve TLS with (needs --tls_key)");
ABSL_FLAG(std::string, tls_key, "", "PEM private key of --tls_cert");
ABSL_FLAG(std::string, tls_client_ca, "",
          "PEM CA that clients' certificates must be signed by (mutual TLS)");
ABSL_FLAG(std::string, tls_client_auth, "require",
          "With --tls_client_ca: 'require' a certificate of every client, "
          "or 'optional': verify one when presented and require it only "
          "with service tokens");
ABSL_FLAG(std::string, auth_public_key, "",
          "PEM public key (ES256) that bearer tokens must be signed with; "
          "every call but health then needs a token");
ABSL_FLAG(std::string, auth_revoked, "",
          "File of revoked token ids, one per line (re-read when it "
          "changes)");
ABSL_FLAG(bool, allow_insecure, false,
          "Listen beyond loopback without TLS and tokens (never with "
          "real data)");

namespace taaco {
namespace {

// Whether the certificate parses and belongs to the key: gRPC itself
// would only fail at the first handshake.
absl::Status CheckKeyPair(const std::string& cert_pem,
                          const std::string& key_pem) {
  std::unique_ptr<BIO, decltype(&BIO_free)> cert_bio(
      BIO_new_mem_buf(cert_pem.data(), static_cast<int>(cert_pem.size())),
      BIO_free);
  std::unique_ptr<X509, decltype(&X509_free)> cert(
      PEM_read_bio_X509(cert_bio.get(), nullptr, nullptr, nullptr), X509_free);
  if (cert == nullptr) {
    return absl::InvalidArgumentError("--tls_cert: not a PEM certificate");
  }
  std::unique_ptr<BIO, decltype(&BIO_free)> key_bio(
      BIO_new_mem_buf(key_pem.data(), static_cast<int>(key_pem.size())),
      BIO_free);
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_bio_PrivateKey(key_bio.get(), nullptr, nullptr, nullptr),
      EVP_PKEY_free);
  if (key == nullptr) {
    return absl::InvalidArgumentError(
        "--tls_key: not an unencrypted PEM private key");
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    return absl::InvalidArgumentError(
        "--tls_key does not belong to --tls_cert");
  }
  if (X509_cmp_current_time(X509_get0_notAfter(cert.get())) < 0) {
    return absl::InvalidArgumentError("--tls_cert has expired");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ServerSecurityOptions> ServerSecurityOptionsFromFlags() {
  ServerSecurityOptions options;
  const std::string client_auth = absl::GetFlag(FLAGS_tls_client_auth);
  if (client_auth != "require" && client_auth != "optional") {
    return absl::InvalidArgumentError(
        "--tls_client_auth: expected require or optional");
  }
  options.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  options.tls_key = absl::GetFlag(FLAGS_tls_key);
  options.tls_client_ca = absl::GetFlag(FLAGS_tls_client_ca);
  options.require_client_certificate = client_auth == "require";
  options.auth_public_key = absl::GetFlag(FLAGS_auth_public_key);
  options.auth_revoked = absl::GetFlag(FLAGS_auth_revoked);
  options.allow_insecure = absl::GetFlag(FLAGS_allow_insecure);
  return options;
}

absl::StatusOr<std::unique_ptr<ServerSecurity>> ServerSecurity::Create(
    const ServerSecurityOptions& options, const std::string& listen) {
  const bool tls = !options.tls_cert.empty() || !options.tls_key.empty();
  const bool tokens = !options.auth_public_key.empty();
  if (tls && (options.tls_cert.empty() || options.tls_key.empty())) {
    return absl::InvalidArgumentError(
        "TLS needs both --tls_cert and --tls_key");
  }
  if (!options.tls_client_ca.empty() && !tls) {
    return absl::InvalidArgumentError(
        "--tls_client_ca needs --tls_cert and --tls_key");
  }
  if (tokens && !tls) {
    return absl::InvalidArgumentError(
        "--auth_public_key needs --tls_cert and --tls_key: tokens must not "
        "travel in the clear");
  }
  if (!options.auth_revoked.empty() && !tokens) {
    return absl::InvalidArgumentError("--auth_revoked needs --auth_public_key");
  }
  if (!IsLoopbackAddress(listen) && !(tls && tokens) &&
      !options.allow_insecure) {
    std::vector<std::string> missing;
    if (!tls) missing.push_back("--tls_cert and --tls_key");
    if (!tokens) missing.push_back("--auth_public_key");
    return absl::FailedPreconditionError(absl::StrCat(
        "refusing to listen on ", listen, " beyond loopback without ",
        absl::StrJoin(missing, " and "),
        " (or --allow_insecure, never with real data)"));
  }
  std::unique_ptr<ServerSecurity> security(new ServerSecurity());
  if (!tls) {
    security->credentials_ = grpc::InsecureServerCredentials();
    security->description_ = "plaintext";
    return security;
  }
  absl::StatusOr<std::string> cert = ReadPemFile(options.tls_cert, "tls_cert");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadPemFile(options.tls_key, "tls_key");
  if (!key.ok()) return key.status();
  if (absl::Status pair = CheckKeyPair(*cert, *key); !pair.ok()) return pair;
  grpc::SslServerCredentialsOptions ssl(
      GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  ssl.pem_key_cert_pairs.push_back({*key, *cert});
  std::vector<std::string> parts = {"tls"};
  const bool client_certificates = !options.tls_client_ca.empty();
  if (client_certificates) {
    absl::StatusOr<std::string> ca =
        ReadPemFile(options.tls_client_ca, "tls_client_ca");
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    ssl.client_certificate_request =
        options.require_client_certificate
            ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
            : GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY;
    parts.push_back(options.require_client_certificate
                        ? "client-certificates"
                        : "optional-client-certificates");
  }
  security->credentials_ = grpc::SslServerCredentials(ssl);
  if (security->credentials_ == nullptr) {
    return absl::InvalidArgumentError(
        "--tls_cert/--tls_key: gRPC does not accept this certificate and key");
  }
  if (tokens) {
    absl::StatusOr<std::string> public_key =
        ReadPemFile(options.auth_public_key, "auth_public_key");
    if (!public_key.ok()) return public_key.status();
    absl::StatusOr<std::unique_ptr<auth::TokenVerifier>> verifier =
        auth::TokenVerifier::Create(*public_key, options.auth_revoked);
    if (!verifier.ok()) return verifier.status();
    const std::shared_ptr<auth::TokenVerifier> shared_verifier =
        std::move(*verifier);
    security->credentials_->SetAuthMetadataProcessor(
        // Also where certificates are required: the one presented must be
        // the token's service's.
        std::make_shared<TokenAuthProcessor>(shared_verifier,
                                             client_certificates));
    security->call_authorizer_ =
        std::make_shared<CallAuthorizer>(shared_verifier);
    parts.push_back("tokens");
  }
  security->description_ = absl::StrJoin(parts, "+");
  return security;
}

}  // namespace taaco
