#ifndef TAACO_COMMON_TESTING_TAACO_STACK_H_
#define TAACO_COMMON_TESTING_TAACO_STACK_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/testing/service_process.h"

namespace taaco::testing {

// The three service binaries on 127.0.0.1 as deployed: concept-scoring with
// the dataset's ratings imported, personalization, feedback-ingest. Each
// keeps its port and SQLite file across Stop/Kill and Restart, so tests can
// crash or stop one and bring it back.
//
// Secure by default, as scripts/run and the compose file run them: every
// port serves TLS with a server certificate from scripts/dev-certs and
// checks tokens signed by its key; concept-scoring requires client
// certificates, the other two verify them when presented and require them
// with service tokens; the services call each other with their own client
// certificate and service token. Clients need ca_file(), a token
// (IssueToken) and, for concept-scoring, a client certificate.
class TaacoStack {
 public:
  enum class Service { kScoring, kPersonalization, kFeedback };

  struct Options {
    // Folder of concept_scores/*.jsonl to import; empty imports nothing.
    std::string import_scores;
    std::string data_dir;  // factory vocabulary for feedback-ingest
    std::vector<std::string> scoring_flags;
    std::vector<std::string> personalization_flags;
    std::vector<std::string> feedback_flags;
    // Where the services' folders go (<root>/scoring, <root>/personalization,
    // <root>/feedback, each with service.db); empty = a fresh temporary
    // folder deleted afterwards. A given root is kept.
    std::string root;
    // TLS, client certificates and tokens as described above; false runs
    // plaintext without tokens (a loopback development set-up).
    bool secure = true;
  };

  // The SQLite file a service uses under `root`.
  static std::string DatabasePath(const std::string& root, Service service);

  static absl::StatusOr<std::unique_ptr<TaacoStack>> Start(Options options);
  ~TaacoStack();

  std::string address(Service service) const;
  bool secure(Service service) const;
  // Takes effect at the service's next Restart (e.g. to measure one
  // service with and without TLS in one run).
  void set_secure(Service service, bool secure);
  // Flags added after the service's own at its next Restart (e.g. to
  // measure a feature on and off in one run); empty removes them.
  void set_extra_flags(Service service, std::vector<std::string> flags) {
    extra_flags_[static_cast<int>(service)] = std::move(flags);
  }

  // The credentials of secure services (valid whether or not a service
  // currently runs secure). They are made once per process by
  // scripts/dev-certs and deleted at exit.
  const std::string& ca_file() const;
  // The certificate and key the services serve TLS with (127.0.0.1 and
  // localhost), for other servers of a test.
  std::string server_cert_file() const;
  std::string server_key_file() const;
  // A client certificate and key of scripts/dev-certs: "operator",
  // "concept-scoring", "personalization" or "feedback-ingest".
  std::string client_cert_file(const std::string& name) const;
  std::string client_key_file(const std::string& name) const;
  // A token signed by the services' key: role "robot", "caregiver",
  // "service" or "operator"; users for robots and caregivers. A negative
  // ttl_seconds makes an expired token.
  absl::StatusOr<std::string> IssueToken(const std::string& role,
                                         const std::string& subject,
                                         const std::vector<std::string>& users,
                                         int ttl_seconds = 3600) const;
  // The private key that signs those tokens (for taaco-admin token --key).
  std::string signing_key_file() const;
  // The services' --auth_revoked file: append a token id to revoke it.
  std::string revocation_file() const { return root_ + "/revoked.txt"; }
  // The running process's id (for load tools that account its CPU time).
  pid_t pid(Service service) const;
  absl::Status Restart(Service service);
  int Stop(Service service);
  void Kill(Service service);

 private:
  TaacoStack() = default;
  absl::Status Launch(Service service);

  std::vector<std::string> SecurityFlags(Service service) const;

  Options options_;
  std::string root_;
  bool secure_[3] = {true, true, true};
  std::vector<std::string> extra_flags_[3];
  bool owns_root_ = true;
  int ports_[3] = {0, 0, 0};
  std::unique_ptr<ServiceProcess> processes_[3];
};

}  // namespace taaco::testing

#endif  // TAACO_COMMON_TESTING_TAACO_STACK_H_
