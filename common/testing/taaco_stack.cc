#include "common/testing/taaco_stack.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/auth/principal.h"
#include "common/auth/token_issuer.h"
#include "common/util/file_contents.h"

namespace taaco::testing {
namespace {

const char* const kBinaries[] = {
    "taaco-concept-scoring", "taaco-personalization", "taaco-feedback-ingest"};
const char* const kNames[] = {"scoring", "personalization", "feedback"};
// The names scripts/dev-certs gives each service's client certificate.
const char* const kCertificateNames[] = {"concept-scoring", "personalization",
                                         "feedback-ingest"};

// scripts/dev-certs' output and the services' own tokens, made once per
// process (a few openssl runs) and removed at exit.
struct ProcessCredentials {
  std::string dir;
  absl::Status status;
};

const ProcessCredentials& Credentials() {
  static const ProcessCredentials* credentials = [] {
    auto* made = new ProcessCredentials();
    char pattern[] = "/tmp/taaco-credentials-XXXXXX";
    if (mkdtemp(pattern) == nullptr) {
      made->status = absl::InternalError("mkdtemp failed");
      return made;
    }
    made->dir = pattern;
    static std::string* to_remove = new std::string(made->dir);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(*to_remove, ignored);
    });
    const std::string command =
        absl::StrCat("bash '", TAACO_SOURCE_DIR, "/scripts/dev-certs' '",
                     made->dir, "/certs' >/dev/null");
    if (std::system(command.c_str()) != 0) {
      made->status = absl::InternalError(
          absl::StrCat("scripts/dev-certs failed: ", command));
      return made;
    }
    absl::StatusOr<std::string> key =
        ReadFileToString(made->dir + "/certs/auth/private.pem");
    for (const char* service : {"personalization", "feedback-ingest"}) {
      if (!key.ok()) break;
      auth::Principal principal;
      principal.subject = service;
      principal.role = auth::Role::kService;
      absl::StatusOr<std::string> token =
          auth::IssueToken(*key, principal, absl::Hours(24));
      if (!token.ok()) {
        made->status = token.status();
        return made;
      }
      std::ofstream(absl::StrCat(made->dir, "/", service, ".token"))
          << *token << "\n";
    }
    if (!key.ok()) made->status = key.status();
    return made;
  }();
  return *credentials;
}

std::string CertificateDir() { return Credentials().dir + "/certs"; }

}  // namespace

absl::StatusOr<std::unique_ptr<TaacoStack>> TaacoStack::Start(Options options) {
  std::unique_ptr<TaacoStack> stack(new TaacoStack());
  stack->options_ = std::move(options);
  for (bool& secure : stack->secure_) secure = stack->options_.secure;
  if (stack->options_.secure && !Credentials().status.ok()) {
    return Credentials().status;
  }
  if (stack->options_.root.empty()) {
    char pattern[] = "/tmp/taaco-stack-XXXXXX";
    if (mkdtemp(pattern) == nullptr)
      return absl::InternalError("mkdtemp failed");
    stack->root_ = pattern;
  } else {
    stack->root_ = stack->options_.root;
    stack->owns_root_ = false;
  }
  std::ofstream(stack->revocation_file(), std::ios::app).flush();
  // Fixed ports for the run's lifetime: feedback-ingest and personalization
  // need each other's address before both are up, and a restarted service
  // must come back where its clients look for it.
  for (int& port : stack->ports_) port = ServiceProcess::ReserveFreePort();
  for (Service service :
       {Service::kScoring, Service::kPersonalization, Service::kFeedback}) {
    if (absl::Status status = stack->Launch(service); !status.ok())
      return status;
  }
  return stack;
}

TaacoStack::~TaacoStack() {
  for (auto& process : processes_) process.reset();
  if (owns_root_) {
    std::error_code ignored;
    std::filesystem::remove_all(root_, ignored);
  }
}

std::string TaacoStack::DatabasePath(const std::string& root, Service service) {
  return absl::StrCat(root, "/", kNames[static_cast<int>(service)],
                      "/service.db");
}

std::string TaacoStack::address(Service service) const {
  return absl::StrCat("127.0.0.1:", ports_[static_cast<int>(service)]);
}

bool TaacoStack::secure(Service service) const {
  return secure_[static_cast<int>(service)];
}

void TaacoStack::set_secure(Service service, bool secure) {
  secure_[static_cast<int>(service)] = secure;
}

const std::string& TaacoStack::ca_file() const {
  static const std::string* file =
      new std::string(CertificateDir() + "/ca.pem");
  return *file;
}

std::string TaacoStack::signing_key_file() const {
  return CertificateDir() + "/auth/private.pem";
}

std::string TaacoStack::server_cert_file() const {
  return CertificateDir() + "/server.pem";
}

std::string TaacoStack::server_key_file() const {
  return CertificateDir() + "/server.key";
}

std::string TaacoStack::client_cert_file(const std::string& name) const {
  return absl::StrCat(CertificateDir(), "/", name, ".pem");
}

std::string TaacoStack::client_key_file(const std::string& name) const {
  return absl::StrCat(CertificateDir(), "/", name, ".key");
}

absl::StatusOr<std::string> TaacoStack::IssueToken(
    const std::string& role, const std::string& subject,
    const std::vector<std::string>& users, int ttl_seconds) const {
  if (!Credentials().status.ok()) return Credentials().status;
  absl::StatusOr<auth::Role> parsed = auth::ParseRole(role);
  if (!parsed.ok()) return parsed.status();
  absl::StatusOr<std::string> key =
      ReadFileToString(CertificateDir() + "/auth/private.pem");
  if (!key.ok()) return key.status();
  auth::Principal principal;
  principal.subject = subject;
  principal.role = *parsed;
  principal.users = users;
  return auth::IssueToken(*key, principal, absl::Seconds(ttl_seconds));
}

std::vector<std::string> TaacoStack::SecurityFlags(Service service) const {
  const int index = static_cast<int>(service);
  const std::string certs = CertificateDir();
  std::vector<std::string> flags;
  if (secure_[index]) {
    flags = {"--tls_cert=" + certs + "/server.pem",
             "--tls_key=" + certs + "/server.key",
             "--tls_client_ca=" + certs + "/ca.pem",
             "--auth_public_key=" + certs + "/auth/public.pem",
             "--auth_revoked=" + revocation_file()};
    if (service != Service::kScoring) {
      flags.push_back("--tls_client_auth=optional");
    }
  }
  // Outgoing calls follow the callees (personalization calls the other
  // two, feedback-ingest calls personalization): a service restarted
  // without TLS still calls its secure peers with certificate and token.
  const bool callees_secure =
      service == Service::kPersonalization
          ? secure(Service::kScoring) || secure(Service::kFeedback)
          : secure(Service::kPersonalization);
  if (service != Service::kScoring && callees_secure) {
    const std::string name = kCertificateNames[index];
    flags.push_back("--tls_ca=" + certs + "/ca.pem");
    flags.push_back("--tls_client_cert=" + certs + "/" + name + ".pem");
    flags.push_back("--tls_client_key=" + certs + "/" + name + ".key");
    flags.push_back(absl::StrCat("--auth_token_file=", Credentials().dir, "/",
                                 name, ".token"));
  }
  return flags;
}

pid_t TaacoStack::pid(Service service) const {
  const auto& process = processes_[static_cast<int>(service)];
  return process != nullptr ? process->pid() : -1;
}

absl::Status TaacoStack::Launch(Service service) {
  const int index = static_cast<int>(service);
  const std::string work_dir = absl::StrCat(root_, "/", kNames[index]);
  std::filesystem::create_directories(work_dir);
  std::vector<std::string> flags = SecurityFlags(service);
  switch (service) {
    case Service::kScoring:
      if (!options_.import_scores.empty()) {
        flags.push_back("--import_scores=" + options_.import_scores);
      }
      flags.insert(flags.end(), options_.scoring_flags.begin(),
                   options_.scoring_flags.end());
      break;
    case Service::kPersonalization:
      flags.push_back("--scoring_addr=" + address(Service::kScoring));
      flags.push_back("--feedback_addr=" + address(Service::kFeedback));
      flags.insert(flags.end(), options_.personalization_flags.begin(),
                   options_.personalization_flags.end());
      break;
    case Service::kFeedback:
      flags.push_back("--personalization_addr=" +
                      address(Service::kPersonalization));
      if (!options_.data_dir.empty())
        flags.push_back("--data_dir=" + options_.data_dir);
      flags.insert(flags.end(), options_.feedback_flags.begin(),
                   options_.feedback_flags.end());
      break;
  }
  flags.insert(flags.end(), extra_flags_[index].begin(),
               extra_flags_[index].end());
  absl::StatusOr<std::unique_ptr<ServiceProcess>> process =
      ServiceProcess::Start(kBinaries[index], flags, address(service),
                            work_dir);
  if (!process.ok()) return process.status();
  processes_[index] = std::move(*process);
  return absl::OkStatus();
}

absl::Status TaacoStack::Restart(Service service) {
  processes_[static_cast<int>(service)].reset();
  return Launch(service);
}

int TaacoStack::Stop(Service service) {
  auto& process = processes_[static_cast<int>(service)];
  return process != nullptr ? process->Stop() : -1;
}

void TaacoStack::Kill(Service service) {
  auto& process = processes_[static_cast<int>(service)];
  if (process != nullptr) process->Kill();
}

}  // namespace taaco::testing
