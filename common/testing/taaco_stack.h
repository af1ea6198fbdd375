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
  };

  // The SQLite file a service uses under `root`.
  static std::string DatabasePath(const std::string& root, Service service);

  static absl::StatusOr<std::unique_ptr<TaacoStack>> Start(Options options);
  ~TaacoStack();

  std::string address(Service service) const;
  // The running process's id (for load tools that account its CPU time).
  pid_t pid(Service service) const;
  absl::Status Restart(Service service);
  int Stop(Service service);
  void Kill(Service service);

 private:
  TaacoStack() = default;
  absl::Status Launch(Service service);

  Options options_;
  std::string root_;
  bool owns_root_ = true;
  int ports_[3] = {0, 0, 0};
  std::unique_ptr<ServiceProcess> processes_[3];
};

}  // namespace taaco::testing

#endif  // TAACO_COMMON_TESTING_TAACO_STACK_H_
