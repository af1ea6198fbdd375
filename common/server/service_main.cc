#include "common/server/service_main.h"

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/metrics/metrics_endpoint.h"
#include "common/server/termination_signal.h"
#include "common/storage/sql_database.h"
#include "common/util/structured_log.h"

ABSL_FLAG(std::string, port_file, "",
          "If set, the bound port is written here once serving");

namespace taaco {

absl::StatusOr<ServerSecurityOptions> ParseServiceFlags(int argc, char** argv) {
  BlockTerminationSignals();
  absl::ParseCommandLine(argc, argv);
  return ServerSecurityOptionsFromFlags();
}

int FailedStart(absl::string_view event, const absl::Status& status) {
  Log(LogLevel::kError, event, {{"error", std::string(status.message())}});
  return 1;
}

int FailedStoreOpen(absl::string_view event, absl::string_view spec,
                    const absl::Status& status) {
  Log(LogLevel::kError, event,
      {{"db", IsPostgresSpec(spec) ? "postgresql" : std::string(spec)},
       {"error", std::string(status.message())}});
  return 1;
}

int ServeUntilTerminated(ServiceHost& host, const std::string& listen,
                         const ServerSecurityOptions& security,
                         const std::function<void()>& on_signal) {
  if (absl::Status started =
          host.Start(listen, absl::GetFlag(FLAGS_port_file), security,
                     metrics::MetricsListenFromFlags());
      !started.ok()) {
    return FailedStart("start_failed", started);
  }
  host.RunUntilTerminated(2.0, on_signal);
  return 0;
}

}  // namespace taaco
