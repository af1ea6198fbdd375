#ifndef TAACO_COMMON_SERVER_CONNECTION_LIMIT_H_
#define TAACO_COMMON_SERVER_CONNECTION_LIMIT_H_

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "grpcpp/impl/server_builder_option.h"

namespace taaco {

// Caps the connections one gRPC server holds at once. The gRPC that Debian
// ships (1.51) has no setting for it, but shows every accepted connection
// to a socket mutator before it reads a byte; this class is that mutator.
// A connection beyond the cap is shut down at once (the client sees the
// connection closed and may retry), so idle or half-open connections can
// never take the process to its file descriptor limit, where gRPC would
// stop accepting anyone.
//
// Connections are counted by descriptor and socket inode; gRPC closes them
// without telling the mutator, so the count is brought up to date (every
// descriptor checked with fstat) when the cap is reached, at most once per
// `recount_interval`, and when the open count is read.
class ConnectionLimit : public std::enable_shared_from_this<ConnectionLimit> {
 public:
  // `service` names the server in the log line of a refusal.
  static std::shared_ptr<ConnectionLimit> Create(
      std::string service, int max_connections,
      absl::Duration recount_interval = absl::Milliseconds(100));

  ConnectionLimit(const ConnectionLimit&) = delete;
  ConnectionLimit& operator=(const ConnectionLimit&) = delete;

  // Installs the limit on a server being built; the server keeps the limit
  // alive as long as it needs it.
  std::unique_ptr<grpc::ServerBuilderOption> BuilderOption();

  // Connections held now.
  int OpenConnections();
  // Connections shut down for being beyond the cap, since start.
  int64_t refused() const { return refused_.load(); }

  // Decides for a connection gRPC just accepted on `fd`: counts it, or
  // shuts it down and returns false. Called by gRPC's accept path.
  bool Admit(int fd);

 private:
  ConnectionLimit(std::string service, int max_connections,
                  absl::Duration recount_interval);

  struct SocketIdentity {
    dev_t device;
    ino_t inode;
  };
  // Drops the descriptors that no longer hold the socket counted.
  void Recount() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  const std::string service_;
  const int max_connections_;
  const absl::Duration recount_interval_;
  std::atomic<int64_t> refused_{0};
  absl::Mutex mutex_;
  absl::flat_hash_map<int, SocketIdentity> open_ ABSL_GUARDED_BY(mutex_);
  absl::Time last_recount_ ABSL_GUARDED_BY(mutex_) = absl::InfinitePast();
};

// Raises this process's soft limit on open descriptors towards `wanted`
// (never above the hard limit) and returns the soft limit then in force.
int64_t RaiseDescriptorLimit(int64_t wanted);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_CONNECTION_LIMIT_H_
