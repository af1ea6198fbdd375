#ifndef TAACO_COMMON_TESTING_SERVICE_PROCESS_H_
#define TAACO_COMMON_TESTING_SERVICE_PROCESS_H_

#include <sys/types.h>

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace taaco::testing {

// One of our service binaries running as a child process on 127.0.0.1 with a
// port the kernel picked (read back from --port_file), in a temporary
// directory of its own. Stopped with SIGTERM on destruction.
class ServiceProcess {
 public:
  // `binary` is a file name in $TAACO_BIN_DIR. It serves on `listen`
  // (default: a free port) and keeps its SQLite file in `work_dir` (the
  // caregiver app, which keeps no data, gets no --db); an empty
  // work_dir makes a fresh one that is deleted with this object. Passing a
  // previous process's work_dir restarts a service on its old data. A
  // non-empty `log_file` receives the service's log (appended, so that it
  // keeps what a killed predecessor wrote); otherwise the log goes to this
  // process's stderr.
  static absl::StatusOr<std::unique_ptr<ServiceProcess>> Start(
      const std::string& binary, std::vector<std::string> extra_flags = {},
      const std::string& listen = "127.0.0.1:0",
      const std::string& work_dir = "", const std::string& log_file = "");

  // A port that was free a moment ago (for services that must know each
  // other's address before both are up).
  static int ReserveFreePort();

  // SIGKILL, no chance to clean up: what a crash looks like.
  void Kill();
  ~ServiceProcess();

  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  const std::string& work_dir() const { return work_dir_; }
  pid_t pid() const { return pid_; }

  // SIGTERM, then waits; returns the exit status (0 on clean shutdown).
  int Stop();

 private:
  ServiceProcess() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  std::string work_dir_;
  bool owns_work_dir_ = true;
};

}  // namespace taaco::testing

#endif  // TAACO_COMMON_TESTING_SERVICE_PROCESS_H_
