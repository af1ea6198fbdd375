#include "common/testing/taaco_stack.h"

#include <filesystem>

#include "absl/strings/str_cat.h"

namespace taaco::testing {
namespace {

const char* const kBinaries[] = {
    "taaco-concept-scoring", "taaco-personalization", "taaco-feedback-ingest"};
const char* const kNames[] = {"scoring", "personalization", "feedback"};

}  // namespace

absl::StatusOr<std::unique_ptr<TaacoStack>> TaacoStack::Start(Options options) {
  std::unique_ptr<TaacoStack> stack(new TaacoStack());
  stack->options_ = std::move(options);
  if (stack->options_.root.empty()) {
    char pattern[] = "/tmp/taaco-stack-XXXXXX";
    if (mkdtemp(pattern) == nullptr)
      return absl::InternalError("mkdtemp failed");
    stack->root_ = pattern;
  } else {
    stack->root_ = stack->options_.root;
    stack->owns_root_ = false;
  }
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

pid_t TaacoStack::pid(Service service) const {
  const auto& process = processes_[static_cast<int>(service)];
  return process != nullptr ? process->pid() : -1;
}

absl::Status TaacoStack::Launch(Service service) {
  const int index = static_cast<int>(service);
  const std::string work_dir = absl::StrCat(root_, "/", kNames[index]);
  std::filesystem::create_directories(work_dir);
  std::vector<std::string> flags;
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
