#include "common/server/connection_limit.h"

#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/util/structured_log.h"
#include "grpc/support/sync.h"
#include "grpcpp/support/channel_arguments.h"
#include "grpcpp/version_info.h"

// gRPC declares its socket mutator in a header it does not install
// (src/core/lib/iomgr/socket_mutator.h); the layout below is that of
// gRPC 1.51, checked against its source. Another version must be checked
// again before this builds.
#if GRPC_CPP_VERSION_MAJOR != 1 || GRPC_CPP_VERSION_MINOR != 51
#error "connection_limit.cc mirrors gRPC 1.51's socket mutator; re-check it"
#endif

namespace {

enum SocketUse {
  kClientConnection = 0,
  kServerListener = 1,
  kServerConnection = 2,
};

struct SocketToMutate {
  int fd;
  SocketUse use;
};

struct SocketMutatorMethods {
  bool (*mutate_fd)(int fd, grpc_socket_mutator* mutator);
  int (*compare)(grpc_socket_mutator* a, grpc_socket_mutator* b);
  void (*destroy)(grpc_socket_mutator* mutator);
  bool (*mutate_fd_2)(const SocketToMutate* socket,
                      grpc_socket_mutator* mutator);
};

}  // namespace

struct grpc_socket_mutator {
  const SocketMutatorMethods* methods;
  gpr_refcount references;
};

namespace taaco {
namespace {

// The mutator gRPC holds: its base first, so that gRPC's pointer is ours.
// gRPC hands it to its threads, and destroys it after the last of them,
// through its own synchronization, which is not instrumented for
// ThreadSanitizer; the two atomics say the same in a way it can see:
// `limit` is published with release and read with acquire, and each use
// ends with a release that destruction acquires.
struct LimitingMutator {
  grpc_socket_mutator base;
  std::atomic<std::shared_ptr<ConnectionLimit>*> limit;
  std::atomic<uint64_t> uses_ended;
};
static_assert(std::is_standard_layout_v<LimitingMutator>);

LimitingMutator* AsLimiting(grpc_socket_mutator* mutator) {
  return reinterpret_cast<LimitingMutator*>(mutator);
}

bool MutateSocket(const SocketToMutate* socket, grpc_socket_mutator* mutator) {
  // Listening sockets and this process's own client connections pass.
  if (socket->use != kServerConnection) return true;
  // A refused connection is shut down, not failed: gRPC 1.51 stops
  // accepting on the whole port when a mutator fails.
  LimitingMutator* limiting = AsLimiting(mutator);
  (void)(*limiting->limit.load(std::memory_order_acquire))->Admit(socket->fd);
  limiting->uses_ended.fetch_add(1, std::memory_order_release);
  return true;
}

bool MutateSocketOfUnknownUse(int /*fd*/, grpc_socket_mutator* /*mutator*/) {
  return true;  // unused: gRPC prefers mutate_fd_2
}

int CompareMutators(grpc_socket_mutator* a, grpc_socket_mutator* b) {
  return a < b ? -1 : (a > b ? 1 : 0);
}

void DestroyMutator(grpc_socket_mutator* mutator) {
  LimitingMutator* limiting = AsLimiting(mutator);
  (void)limiting->uses_ended.load(std::memory_order_acquire);
  delete limiting->limit.load(std::memory_order_acquire);
  delete limiting;
}

constexpr SocketMutatorMethods kLimitingMethods = {
    MutateSocketOfUnknownUse, CompareMutators, DestroyMutator, MutateSocket};

class LimitOption final : public grpc::ServerBuilderOption {
 public:
  explicit LimitOption(std::shared_ptr<ConnectionLimit> limit)
      : limit_(std::move(limit)) {}

  void UpdateArguments(grpc::ChannelArguments* arguments) override {
    auto* mutator = new LimitingMutator;
    mutator->base.methods = &kLimitingMethods;
    gpr_ref_init(&mutator->base.references, 1);
    mutator->uses_ended.store(0, std::memory_order_relaxed);
    mutator->limit.store(new std::shared_ptr<ConnectionLimit>(limit_),
                         std::memory_order_release);
    // The arguments take this reference; the server takes its own.
    arguments->SetSocketMutator(&mutator->base);
  }
  void UpdatePlugins(
      std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>*) override {}

 private:
  std::shared_ptr<ConnectionLimit> limit_;
};

}  // namespace

std::shared_ptr<ConnectionLimit> ConnectionLimit::Create(
    std::string service, int max_connections, absl::Duration recount_interval) {
  return std::shared_ptr<ConnectionLimit>(new ConnectionLimit(
      std::move(service), max_connections, recount_interval));
}

ConnectionLimit::ConnectionLimit(std::string service, int max_connections,
                                 absl::Duration recount_interval)
    : service_(std::move(service)),
      max_connections_(std::max(1, max_connections)),
      recount_interval_(recount_interval) {}

std::unique_ptr<grpc::ServerBuilderOption> ConnectionLimit::BuilderOption() {
  return std::make_unique<LimitOption>(shared_from_this());
}

int ConnectionLimit::OpenConnections() {
  absl::MutexLock lock(&mutex_);
  Recount();
  return static_cast<int>(open_.size());
}

bool ConnectionLimit::Admit(int fd) {
  struct stat socket_status {};
  // A descriptor that cannot be looked at cannot be counted either; gRPC
  // will find it as broken.
  if (fstat(fd, &socket_status) != 0) return true;
  int open = 0;
  {
    absl::MutexLock lock(&mutex_);
    if (static_cast<int>(open_.size()) >= max_connections_ &&
        absl::Now() - last_recount_ >= recount_interval_) {
      Recount();
    }
    open = static_cast<int>(open_.size());
    // A descriptor counted before and closed since is this connection now.
    auto counted = open_.find(fd);
    if (counted != open_.end()) --open;
    if (open < max_connections_) {
      open_[fd] = {socket_status.st_dev, socket_status.st_ino};
      return true;
    }
  }
  // Counted before the peer can notice, so whoever sees the refusal also
  // sees it counted.
  const int64_t refused = refused_.fetch_add(1) + 1;
  // Closed with a reset, so that the refused connection leaves no
  // TIME_WAIT behind on this side.
  const linger reset_on_close{1, 0};
  setsockopt(fd, SOL_SOCKET, SO_LINGER, &reset_on_close,
             sizeof(reset_on_close));
  shutdown(fd, SHUT_RDWR);
  Log(LogLevel::kWarning, "connection_refused",
      {{"service", service_},
       {"open", absl::StrCat(open)},
       {"max_connections", absl::StrCat(max_connections_)},
       {"refused", absl::StrCat(refused)}});
  return false;
}

void ConnectionLimit::Recount() {
  last_recount_ = absl::Now();
  for (auto it = open_.begin(); it != open_.end();) {
    struct stat now {};
    const bool same_socket =
        fstat(it->first, &now) == 0 && S_ISSOCK(now.st_mode) &&
        now.st_dev == it->second.device && now.st_ino == it->second.inode;
    if (same_socket) {
      ++it;
    } else {
      open_.erase(it++);
    }
  }
}

int64_t RaiseDescriptorLimit(int64_t wanted) {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0) return -1;
  if (static_cast<int64_t>(limit.rlim_cur) < wanted) {
    rlimit raised = limit;
    raised.rlim_cur =
        limit.rlim_max == RLIM_INFINITY
            ? static_cast<rlim_t>(wanted)
            : std::min(limit.rlim_max, static_cast<rlim_t>(wanted));
    if (setrlimit(RLIMIT_NOFILE, &raised) == 0) limit = raised;
  }
  return static_cast<int64_t>(limit.rlim_cur);
}

}  // namespace taaco
