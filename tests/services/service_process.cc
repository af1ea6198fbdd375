#include "tests/services/service_process.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"

namespace taaco::testing {

absl::StatusOr<std::unique_ptr<ServiceProcess>> ServiceProcess::Start(
    const std::string& binary, std::vector<std::string> extra_flags) {
  const char* bin_dir = std::getenv("TAACO_BIN_DIR");
  if (bin_dir == nullptr) {
    return absl::FailedPreconditionError("TAACO_BIN_DIR is not set");
  }
  const std::string path = absl::StrCat(bin_dir, "/", binary);
  std::unique_ptr<ServiceProcess> process(new ServiceProcess());
  char pattern[] = "/tmp/taaco-service-XXXXXX";
  if (mkdtemp(pattern) == nullptr) return absl::InternalError("mkdtemp failed");
  process->work_dir_ = pattern;
  const std::string port_file = process->work_dir_ + "/port";
  std::vector<std::string> args = {path, "--listen=127.0.0.1:0",
                                   "--port_file=" + port_file,
                                   "--db=" + process->work_dir_ + "/service.db"};
  args.insert(args.end(), extra_flags.begin(), extra_flags.end());
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    argv.push_back(nullptr);
    execv(path.c_str(), argv.data());
    _exit(127);
  }
  process->pid_ = pid;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in(port_file);
    if (in >> process->port_ && process->port_ > 0) return process;
    int status;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      process->pid_ = -1;
      return absl::InternalError(absl::StrCat(binary, " exited during start-up"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return absl::DeadlineExceededError(absl::StrCat(binary, " did not start"));
}

int ServiceProcess::Stop() {
  if (pid_ < 0) return -1;
  kill(pid_, SIGTERM);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

ServiceProcess::~ServiceProcess() {
  if (pid_ >= 0) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
  std::error_code ignored;
  std::filesystem::remove_all(work_dir_, ignored);
}

}  // namespace taaco::testing
