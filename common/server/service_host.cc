#include "common/server/service_host.h"

#include <algorithm>
#include <chrono>
#include <csignal>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/api/limits.h"
#include "common/core/kernels/kernels.h"
#include "common/metrics/rpc_metrics_interceptor.h"
#include "common/server/audit_interceptor.h"
#include "common/server/authorized_service.h"
#include "common/server/connection_limit.h"
#include "common/server/logged_user_ids_flags.h"
#include "common/server/malformed_request_interceptor.h"
#include "common/server/termination_signal.h"
#include "common/util/port_file.h"
#include "common/util/status_macros.h"
#include "common/util/structured_log.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/impl/service_type.h"

ABSL_FLAG(absl::Duration, handshake_timeout, absl::Seconds(10),
          "A connection that has not completed its TLS handshake by then is "
          "closed");
ABSL_FLAG(absl::Duration, max_connection_idle, absl::Seconds(60),
          "A connection with no call in flight for this long is closed "
          "(clients reconnect when they next call)");
ABSL_FLAG(int, max_connections, 2000,
          "Connections held at once; one beyond is closed as it arrives "
          "(calls on the connections held go on)");

namespace taaco {

ServiceHost::ServiceHost(std::string name) : name_(std::move(name)) {
  writable_metric_ = metrics::ScrapeTimeMetrics::Get()->Add(
      "taaco_storage_writable",
      "1 while writes to the service's storage get through, 0 from a failed "
      "write (full disk, lost database server) until one succeeds",
      prometheus::MetricType::Gauge, {{"service", name_}},
      [this] { return storage_writable_.load() ? 1.0 : 0.0; });
}

ServiceHost::~ServiceHost() { Shutdown(0); }

void ServiceHost::AddService(grpc::Service* service, std::string full_name) {
  services_.emplace_back(service, std::move(full_name));
}

absl::Status ServiceHost::Start(const std::string& listen,
                                const std::string& port_file,
                                const ServerSecurityOptions& security,
                                const std::string& metrics_listen) {
#ifdef NDEBUG
  // Deadlock detection of absl::Mutex is on in Debian's build and costs a
  // graph update per lock; release builds do not pay for it (Debug builds,
  // the TSan one among them, keep it).
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
#endif
  // Before anything logs a user.
  RETURN_IF_ERROR(ConfigureLoggedUserIdsFromFlags());
  // The model's kernels are chosen now, so that a TAACO_KERNELS this CPU
  // cannot run stops the service here rather than at the first Predict.
  if (absl::StatusOr<kernels::KernelLevel> level = kernels::InitKernels();
      !level.ok()) {
    return level.status();
  }
  Log(LogLevel::kInfo, "kernels",
      {{"service", name_}, {"choice", kernels::DescribeKernelChoice()}});
  absl::StatusOr<std::unique_ptr<ServerSecurity>> port_security =
      ServerSecurity::Create(security, listen);
  if (!port_security.ok()) return port_security.status();
  if (!metrics_listen.empty()) {
    absl::StatusOr<std::unique_ptr<metrics::MetricsEndpoint>> endpoint =
        metrics::MetricsEndpoint::Start(metrics_listen);
    if (!endpoint.ok()) return endpoint.status();
    metrics_ = *std::move(endpoint);
    Log(LogLevel::kInfo, "metrics_listening",
        {{"service", name_},
         {"address", metrics_listen},
         {"port", absl::StrCat(metrics_->port())}});
  }
  // A file size limit (RLIMIT_FSIZE) must fail the write, as a full disk
  // does, not kill the process.
  std::signal(SIGXFSZ, SIG_IGN);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(listen, (*port_security)->credentials(), &port_);
  AddConnectionLimit(builder);
  // Feedback imports and batch predictions can exceed gRPC's 4 MB default;
  // the limits keep every legal request below this.
  builder.SetMaxReceiveMessageSize(static_cast<int>(limits::kMessageBytes));
  builder.SetMaxSendMessageSize(static_cast<int>(limits::kMessageBytes));
  // Idle connections cost a file descriptor and tens of kilobytes each:
  // neither a client that never finishes its handshake nor one that
  // connected and went quiet keeps them for long.
  builder.AddChannelArgument(
      GRPC_ARG_SERVER_HANDSHAKE_TIMEOUT_MS,
      static_cast<int>(absl::ToInt64Milliseconds(std::max(
          absl::Milliseconds(1), absl::GetFlag(FLAGS_handshake_timeout)))));
  builder.AddChannelArgument(
      GRPC_ARG_MAX_CONNECTION_IDLE_MS,
      static_cast<int>(absl::ToInt64Milliseconds(std::max(
          absl::Milliseconds(1), absl::GetFlag(FLAGS_max_connection_idle)))));
  std::vector<std::string> service_names;
  for (auto& [unused_service, full_name] : services_) {
    service_names.push_back(full_name);
  }
  std::vector<
      std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>>
      interceptors;
  // First, so that the metrics count the status the caller gets.
  interceptors.push_back(
      std::make_unique<MalformedRequestInterceptorFactory>());
  interceptors.push_back(
      std::make_unique<metrics::RpcMetricsInterceptorFactory>(name_,
                                                              service_names));
  if (audit_log_ != nullptr) {
    interceptors.push_back(std::make_unique<AuditInterceptorFactory>(
        audit_log_, (*port_security)->call_authorizer()));
  }
  builder.experimental().SetInterceptorCreators(std::move(interceptors));
  for (auto& [service, unused_name] : services_) {
    if (auto* authorized = dynamic_cast<AuthorizedService*>(service)) {
      authorized->set_call_authorizer((*port_security)->call_authorizer());
    }
    builder.RegisterService(service);
  }
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port_ == 0) {
    return absl::UnavailableError(
        absl::StrCat(name_, ": cannot listen on ", listen));
  }
  {
    absl::MutexLock lock(&server_mutex_);
    server_ = std::move(server);
  }
  // Refused oversized requests and parsed imports leave freed memory
  // behind; 32 MB of it is handed back within seconds.
  trimmer_ = std::make_unique<FreeMemoryTrimmer>(absl::Seconds(2), 32 << 20);
  SetServing(true);
  if (health_check_) {
    health_poller_ = std::make_unique<PeriodicTask>(absl::Seconds(1),
                                                    [this] { PollHealth(); });
  }
  if (!port_file.empty()) RETURN_IF_ERROR(WritePortFile(port_file, port_));
  Log((*port_security)->description() == "plaintext" ? LogLevel::kWarning
                                                     : LogLevel::kInfo,
      "listening",
      {{"service", name_},
       {"address", listen},
       {"port", absl::StrCat(port_)},
       {"security", (*port_security)->description()}});
  return absl::OkStatus();
}

void ServiceHost::AddConnectionLimit(grpc::ServerBuilder& builder) {
  const int max_connections = std::max(1, absl::GetFlag(FLAGS_max_connections));
  // Room for the connections, and for files, outgoing channels and the
  // metrics endpoint besides.
  const int64_t wanted_descriptors = int64_t{max_connections} + 1024;
  const int64_t descriptors = RaiseDescriptorLimit(wanted_descriptors);
  if (descriptors < wanted_descriptors) {
    Log(LogLevel::kWarning, "descriptor_limit",
        {{"service", name_},
         {"limit", absl::StrCat(descriptors)},
         {"max_connections", absl::StrCat(max_connections)},
         {"error",
          "the process may run out of file descriptors before "
          "--max_connections is reached; raise its hard limit"}});
  }
  connection_limit_ = ConnectionLimit::Create(name_, max_connections);
  builder.SetOption(connection_limit_->BuilderOption());
  std::shared_ptr<ConnectionLimit> limit = connection_limit_;
  connection_metrics_.push_back(metrics::ScrapeTimeMetrics::Get()->Add(
      "taaco_connections_open",
      "gRPC connections the service holds (at most --max_connections)",
      prometheus::MetricType::Gauge, {{"service", name_}},
      [limit] { return static_cast<double>(limit->OpenConnections()); }));
  connection_metrics_.push_back(metrics::ScrapeTimeMetrics::Get()->Add(
      "taaco_connections_refused_total",
      "connections closed on arrival because --max_connections were held",
      prometheus::MetricType::Counter, {{"service", name_}},
      [limit] { return static_cast<double>(limit->refused()); }));
}

void ServiceHost::SetServing(bool serving) {
  absl::MutexLock lock(&server_mutex_);
  if (server_ == nullptr || shutting_down_) return;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  if (health == nullptr) return;
  health->SetServingStatus(serving);
  for (auto& [unused_service, full_name] : services_) {
    health->SetServingStatus(full_name, serving);
    health->SetServingStatus(
        full_name + ".storage",
        serving && storage_healthy_.load() && storage_writable_.load());
  }
}

void ServiceHost::PollHealth() {
  const absl::Status status = health_check_();
  if (status.ok() == health_check_passed_) return;
  health_check_passed_ = status.ok();
  SetServing(health_check_passed_);
  Log(health_check_passed_ ? LogLevel::kInfo : LogLevel::kError, "health",
      {{"service", name_},
       {"serving", health_check_passed_ ? "true" : "false"},
       {"error", std::string(status.message())}});
}

void ServiceHost::SetStorageHealthy(bool healthy) {
  if (storage_healthy_.exchange(healthy) != healthy) {
    Log(healthy ? LogLevel::kInfo : LogLevel::kError, "storage_health",
        {{"service", name_}, {"healthy", healthy ? "true" : "false"}});
  }
  UpdateStorageEntry();
}

void ServiceHost::SetStorageWritable(bool writable) {
  if (storage_writable_.exchange(writable) != writable) {
    Log(writable ? LogLevel::kInfo : LogLevel::kError, "storage_writable",
        {{"service", name_}, {"writable", writable ? "true" : "false"}});
  }
  UpdateStorageEntry();
}

void ServiceHost::UpdateStorageEntry() {
  absl::MutexLock lock(&server_mutex_);
  if (server_ == nullptr || shutting_down_) return;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  if (health == nullptr) return;
  const bool serving = storage_healthy_.load() && storage_writable_.load();
  for (auto& [unused_service, full_name] : services_) {
    health->SetServingStatus(full_name + ".storage", serving);
  }
}

void ServiceHost::RunUntilTerminated(double grace_seconds,
                                     const std::function<void()>& on_signal) {
  const int signal_number = WaitForTerminationSignal();
  Log(LogLevel::kInfo, "shutting_down",
      {{"service", name_}, {"signal", absl::StrCat(signal_number)}});
  if (on_signal) on_signal();
  Shutdown(grace_seconds);
}

void ServiceHost::Shutdown(double grace_seconds) {
  // Stopped first: it sets the serving state, which shutdown now owns.
  health_poller_.reset();
  grpc::Server* server = nullptr;
  {
    absl::MutexLock lock(&server_mutex_);
    if (server_ == nullptr || shutting_down_) return;
    grpc::HealthCheckServiceInterface* health =
        server_->GetHealthCheckService();
    if (health != nullptr) health->SetServingStatus(false);
    for (auto& [unused_service, full_name] : services_) {
      if (health == nullptr) break;
      health->SetServingStatus(full_name, false);
      health->SetServingStatus(full_name + ".storage", false);
    }
    // From here on the health setters leave the server alone; the wait
    // below happens without the lock, since a handler that is being
    // waited for may itself report storage health.
    shutting_down_ = true;
    server = server_.get();
  }
  const auto deadline =
      std::chrono::system_clock::now() +
      std::chrono::milliseconds(static_cast<int64_t>(grace_seconds * 1000));
  server->Shutdown(deadline);
  server->Wait();
  {
    absl::MutexLock lock(&server_mutex_);
    server_.reset();
    shutting_down_ = false;
  }
  Log(LogLevel::kInfo, "stopped", {{"service", name_}});
}

}  // namespace taaco
