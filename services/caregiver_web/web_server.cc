#include "services/caregiver_web/web_server.h"

#include <openssl/ssl.h>

#include <memory>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "absl/time/clock.h"
#include "common/auth/bearer_header.h"
#include "common/util/loopback_address.h"
#include "common/util/structured_log.h"
#include "httplib.h"
#include "services/caregiver_web/static_assets.h"

namespace taaco {
namespace {

constexpr absl::string_view kApiPrefix = "/api/v1/";
constexpr char kJson[] = "application/json; charset=utf-8";
constexpr char kText[] = "text/plain; charset=utf-8";

// Whole seconds and microseconds, as cpp-httplib takes its timeouts.
std::pair<time_t, time_t> SecondsAndMicros(absl::Duration duration) {
  const int64_t micros = absl::ToInt64Microseconds(duration);
  return {static_cast<time_t>(micros / 1000000),
          static_cast<time_t>(micros % 1000000)};
}

}  // namespace

// Scripts, styles, images and calls only from the app's own origin, nothing
// inline or evaluated, no plugins, no framing, forms and <base> nowhere.
const char CaregiverWebServer::kContentSecurityPolicy[] =
    "default-src 'none'; script-src 'self'; style-src 'self'; "
    "img-src 'self'; connect-src 'self'; form-action 'none'; "
    "base-uri 'none'; frame-ancestors 'none'";

absl::StatusOr<std::unique_ptr<CaregiverWebServer>> CaregiverWebServer::Start(
    const WebServerOptions& options, const CaregiverApi* api) {
  const bool tls = !options.tls_cert.empty() || !options.tls_key.empty();
  if (tls && (options.tls_cert.empty() || options.tls_key.empty())) {
    return absl::InvalidArgumentError(
        "TLS needs both --tls_cert and --tls_key");
  }
  if (!tls && !IsLoopbackAddress(options.listen)) {
    return absl::FailedPreconditionError(absl::StrCat(
        "refusing to serve ", options.listen,
        " beyond loopback without --tls_cert and --tls_key: sign-in tokens "
        "would travel in the clear"));
  }
  if (options.threads < 2) {
    return absl::InvalidArgumentError("--http_threads: at least 2");
  }
  const size_t colon = options.listen.rfind(':');
  int port = -1;
  if (colon == std::string::npos ||
      !absl::SimpleAtoi(options.listen.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("--listen: not HOST:PORT: ", options.listen));
  }
  std::string host = options.listen.substr(0, colon);
  if (absl::StartsWith(host, "[") && absl::EndsWith(host, "]")) {
    host = host.substr(1, host.size() - 2);
  }

  std::unique_ptr<CaregiverWebServer> server(
      new CaregiverWebServer(options, api));
  server->tls_ = tls;
  if (tls) {
    // The key stays in its own file; protocols before TLS 1.2 are off.
    auto setup = [&options](SSL_CTX& context) {
      return SSL_CTX_set_min_proto_version(&context, TLS1_2_VERSION) == 1 &&
             SSL_CTX_use_certificate_chain_file(
                 &context, options.tls_cert.c_str()) == 1 &&
             SSL_CTX_use_PrivateKey_file(&context, options.tls_key.c_str(),
                                         SSL_FILETYPE_PEM) == 1 &&
             SSL_CTX_check_private_key(&context) == 1;
    };
    auto secure = std::make_unique<httplib::SSLServer>(setup);
    if (!secure->is_valid()) {
      return absl::InvalidArgumentError(
          "--tls_cert, --tls_key: not a readable certificate chain and its "
          "key");
    }
    server->server_ = std::move(secure);
  } else {
    server->server_ = std::make_unique<httplib::Server>();
  }
  httplib::Server& http = *server->server_;
  const int threads = options.threads;
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  const auto [read_s, read_us] = SecondsAndMicros(options.request_timeout);
  http.set_read_timeout(read_s, read_us);
  http.set_write_timeout(read_s, read_us);
  http.set_keep_alive_timeout(
      std::max<time_t>(1, SecondsAndMicros(options.keep_alive).first));
  http.set_keep_alive_max_count(100);
  // Refused with 413 before the handler runs.
  http.set_payload_max_length(options.max_request_bytes);

  CaregiverWebServer* self = server.get();
  http.Get("/healthz", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content("ok\n", kText);
  });
  http.Get(".*", [](const httplib::Request& req, httplib::Response& res) {
    const StaticAsset* asset = FindStaticAsset(req.path);
    if (asset == nullptr) {
      res.status = 404;
      res.set_content("not found\n", kText);
      return;
    }
    // Revalidated on every load, so that a new release is seen at once.
    res.set_header("Cache-Control", "no-cache");
    res.set_content(std::string(asset->body), std::string(asset->content_type));
  });
  http.Post(absl::StrCat(kApiPrefix, ".*"),
            [self](const httplib::Request& req, httplib::Response& res) {
              self->ServeApi(req, res);
            });
  // Library-made answers (413, 404 of other methods...) get a body in the
  // API's form and, like every answer, the security headers.
  http.set_error_handler(
      [](const httplib::Request& req, httplib::Response& res) {
        if (!res.body.empty()) return;
        if (absl::StartsWith(req.path, kApiPrefix)) {
          res.set_content(
              ErrorJson(res.status == 413 ? "INVALID_ARGUMENT" : "NOT_FOUND",
                        res.status == 413 ? "request: too large"
                                          : "no such address in the API"),
              kJson);
        } else {
          res.set_content(absl::StrCat(res.status, "\n"), kText);
        }
      });
  http.set_post_routing_handler(
      [self](const httplib::Request&, httplib::Response& res) {
        self->AddSecurityHeaders(res);
      });

  server->port_ = port == 0 ? http.bind_to_any_port(host)
                            : (http.bind_to_port(host, port) ? port : -1);
  if (server->port_ <= 0) {
    return absl::UnavailableError(
        absl::StrCat("could not listen on ", options.listen));
  }
  // Bound already: connections wait in the backlog until the loop runs. A
  // stop() before the loop runs would be lost, so Start returns only once
  // it does.
  server->listener_ = std::thread([&http] { http.listen_after_bind(); });
  for (int wait = 0; !http.is_running() && wait < 5000; ++wait) {
    absl::SleepFor(absl::Milliseconds(1));
  }
  if (!http.is_running())
    return absl::InternalError("the server did not start");
  return server;
}

CaregiverWebServer::CaregiverWebServer(const WebServerOptions& options,
                                       const CaregiverApi* api)
    : options_(options), api_(api) {}

CaregiverWebServer::~CaregiverWebServer() {
  if (server_ != nullptr) server_->stop();
  if (listener_.joinable()) listener_.join();
}

void CaregiverWebServer::AddSecurityHeaders(httplib::Response& res) const {
  res.set_header("Content-Security-Policy", kContentSecurityPolicy);
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("X-Frame-Options", "DENY");
  res.set_header("Cross-Origin-Opener-Policy", "same-origin");
  res.set_header("Cross-Origin-Resource-Policy", "same-origin");
  res.set_header("Permissions-Policy",
                 "camera=(), microphone=(), geolocation=()");
  if (tls_) {
    res.set_header("Strict-Transport-Security", "max-age=31536000");
  }
}

void CaregiverWebServer::ServeApi(const httplib::Request& req,
                                  httplib::Response& res) const {
  const absl::Time start = absl::Now();
  const std::string method = req.path.substr(kApiPrefix.size());
  // Only names the API knows reach the log.
  const std::string logged = api_->Forwards(method) ? method : "(unknown)";
  auto respond = [&](const CaregiverApi::Reply& reply) {
    res.status = reply.http_status;
    res.set_header("Cache-Control", "no-store");
    res.set_content(reply.json, kJson);
    // The method and the outcome only: no token, no user, no content.
    Log(LogLevel::kInfo, "api_call",
        {{"method", logged},
         {"http_status", absl::StrCat(reply.http_status)},
         {"ms", absl::StrCat(absl::ToInt64Milliseconds(absl::Now() - start))}});
  };
  if (!absl::StartsWithIgnoreCase(req.get_header_value("Content-Type"),
                                  "application/json")) {
    // Also what keeps plain HTML forms of other sites out.
    respond({415, ErrorJson("INVALID_ARGUMENT",
                            "requests are JSON (application/json)")});
    return;
  }
  const std::string authorization = req.get_header_value("Authorization");
  const absl::StatusOr<absl::string_view> token = BearerToken(authorization);
  if (!token.ok()) {
    respond({401, ErrorJson("UNAUTHENTICATED",
                            "sign in with the token your operator gave you")});
    return;
  }
  respond(api_->Handle(method, *token, req.body));
}

}  // namespace taaco
