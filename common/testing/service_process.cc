#include "common/testing/service_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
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
    const std::string& binary, std::vector<std::string> extra_flags,
    const std::string& listen, const std::string& work_dir,
    const std::string& log_file) {
  const char* bin_dir = std::getenv("TAACO_BIN_DIR");
  if (bin_dir == nullptr) {
    return absl::FailedPreconditionError("TAACO_BIN_DIR is not set");
  }
  const std::string path = absl::StrCat(bin_dir, "/", binary);
  std::unique_ptr<ServiceProcess> process(new ServiceProcess());
  if (work_dir.empty()) {
    char pattern[] = "/tmp/taaco-service-XXXXXX";
    if (mkdtemp(pattern) == nullptr)
      return absl::InternalError("mkdtemp failed");
    process->work_dir_ = pattern;
  } else {
    process->work_dir_ = work_dir;
    process->owns_work_dir_ = false;
  }
  const std::string port_file = process->work_dir_ + "/port";
  std::filesystem::remove(port_file);
  std::vector<std::string> args = {path, "--listen=" + listen,
                                   "--port_file=" + port_file};
  // The caregiver app keeps no data of its own.
  if (binary != "taaco-caregiver-web") {
    args.push_back("--db=" + process->work_dir_ + "/service.db");
  }
  args.insert(args.end(), extra_flags.begin(), extra_flags.end());
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    // A test that dies (an assertion, a sanitizer's report) must not leave
    // its services running: they would hold ctest's output pipe open and
    // the ports. (Tied to the forking thread; tests start services from
    // their main thread.)
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    if (!log_file.empty()) {
      const int fd = open(log_file.c_str(),
                          O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
      if (fd < 0 || dup2(fd, STDERR_FILENO) < 0) _exit(127);
    }
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    argv.push_back(nullptr);
    execv(path.c_str(), argv.data());
    _exit(127);
  }
  process->pid_ = pid;
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in(port_file);
    if (in >> process->port_ && process->port_ > 0) return process;
    int status;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      process->pid_ = -1;
      return absl::InternalError(
          absl::StrCat(binary, " exited during start-up"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return absl::DeadlineExceededError(absl::StrCat(binary, " did not start"));
}

int ServiceProcess::ReserveFreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address));
  socklen_t length = sizeof(address);
  getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  close(fd);
  return ntohs(address.sin_port);
}

void ServiceProcess::Kill() {
  if (pid_ < 0) return;
  kill(pid_, SIGKILL);
  waitpid(pid_, nullptr, 0);
  pid_ = -1;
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
  if (owns_work_dir_) {
    std::error_code ignored;
    std::filesystem::remove_all(work_dir_, ignored);
  }
}

}  // namespace taaco::testing
