#ifndef TAACO_COMMON_SERVER_SERVICE_HOST_H_
#define TAACO_COMMON_SERVER_SERVICE_HOST_H_

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "common/audit/audit_log.h"
#include "common/metrics/metrics_endpoint.h"
#include "common/metrics/scrape_time_metrics.h"
#include "common/server/connection_limit.h"
#include "common/server/server_security.h"
#include "common/util/free_memory_trimmer.h"
#include "common/util/periodic_task.h"
#include "grpcpp/grpcpp.h"

namespace taaco {

// Runs gRPC services on one address with server reflection and the standard
// health service, the way every TAACo binary is deployed.
class ServiceHost {
 public:
  // `name` appears in logs, e.g. "concept-scoring".
  explicit ServiceHost(std::string name);
  ~ServiceHost();

  ServiceHost(const ServiceHost&) = delete;
  ServiceHost& operator=(const ServiceHost&) = delete;

  // Registers a service before Start; it must outlive the host. Its full name
  // (e.g. "taaco.v1.ConceptScoring") is reported by the health service.
  void AddService(grpc::Service* service, std::string full_name);

  // Before Start: audited calls (auth::IsAudited) are recorded in `log`,
  // which must outlive the host.
  void set_audit_log(AuditLog* log) { audit_log_ = log; }

  // Before Start: from Start until Shutdown the host asks `check` every
  // second, and while it fails every registered service is NOT_SERVING
  // (a dependency nothing can be answered without, such as
  // concept-scoring's cache file); each change is logged as "health".
  void set_health_check(std::function<absl::Status()> check) {
    health_check_ = std::move(check);
  }

  // Binds `listen` (HOST:PORT; port 0 picks a free one) and starts serving
  // with `security` (TLS, client certificates, tokens; ServerSecurity
  // refuses an unsafe combination). If `port_file` is non-empty, the bound
  // port is written there once serving, so that tests can start binaries
  // on free ports without races.
  // With `metrics_listen` (HOST:PORT), the process's Prometheus metrics
  // are served there too, until the host is destroyed.
  absl::Status Start(const std::string& listen, const std::string& port_file,
                     const ServerSecurityOptions& security = {},
                     const std::string& metrics_listen = "");

  // The port actually bound; valid after Start.
  int port() const { return port_; }

  // The metrics port bound, 0 if none. Every call of the registered
  // services is counted whether or not metrics are served.
  int metrics_port() const {
    return metrics_ == nullptr ? 0 : metrics_->port();
  }

  // Sets every registered service (and the overall "" entry) SERVING or
  // NOT_SERVING, e.g. while a dependency such as the cache is unusable.
  // Thread-safe, also against a concurrent Shutdown (then a no-op).
  void SetServing(bool serving);

  // Reports whether the service's stored data is sound, as the health
  // entry "<full name>.storage" of each registered service (e.g.
  // "taaco.v1.Personalization.storage"): NOT_SERVING once a corrupt record
  // or model blob was found, while the service itself keeps answering
  // everything else. Thread-safe; may be called before Start.
  void SetStorageHealthy(bool healthy);
  // Reports whether writes to the service's storage get through: the same
  // health entry is NOT_SERVING from a failed write (a full disk, a lost
  // database server) until one succeeds again, and the metric
  // taaco_storage_writable says so. Thread-safe; may be called before
  // Start.
  void SetStorageWritable(bool writable);

  // Blocks until SIGINT/SIGTERM, runs `on_signal` (e.g. to stop waiting on
  // a dependency, so that in-flight calls can finish), then shuts down
  // gracefully (in-flight calls get `grace_seconds` to finish).
  void RunUntilTerminated(double grace_seconds = 2.0,
                          const std::function<void()>& on_signal = nullptr);

  // Shuts down now; used by tests and by RunUntilTerminated.
  void Shutdown(double grace_seconds);

 private:
  std::string name_;
  std::vector<std::pair<grpc::Service*, std::string>> services_;
  AuditLog* audit_log_ = nullptr;
  absl::Mutex server_mutex_;
  // Written only by Start and Shutdown; the health setters read it.
  std::unique_ptr<grpc::Server> server_ ABSL_GUARDED_BY(server_mutex_);
  bool shutting_down_ ABSL_GUARDED_BY(server_mutex_) = false;
  int port_ = 0;
  std::atomic<bool> storage_healthy_{true};
  std::atomic<bool> storage_writable_{true};
  // Caps the connections held (--max_connections) and exports their count.
  void AddConnectionLimit(grpc::ServerBuilder& builder);
  std::shared_ptr<ConnectionLimit> connection_limit_;
  std::vector<metrics::ScrapeTimeMetrics::Handle> connection_metrics_;
  // The storage entry's state from both of the above.
  void UpdateStorageEntry();
  // One run of the health check; changes the serving state if it changed.
  void PollHealth();
  std::function<absl::Status()> health_check_;
  bool health_check_passed_ = true;  // only PollHealth's thread
  std::unique_ptr<PeriodicTask> health_poller_;
  metrics::ScrapeTimeMetrics::Handle writable_metric_;
  std::unique_ptr<metrics::MetricsEndpoint> metrics_;
  std::unique_ptr<FreeMemoryTrimmer> trimmer_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_SERVICE_HOST_H_
