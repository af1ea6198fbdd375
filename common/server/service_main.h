#ifndef TAACO_COMMON_SERVER_SERVICE_MAIN_H_
#define TAACO_COMMON_SERVER_SERVICE_MAIN_H_

// What the three service binaries' mains share: the start-up checks in one
// order and failures logged in one shape.

#include <functional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/server/server_security.h"
#include "common/server/service_host.h"

namespace taaco {

// Blocks SIGINT and SIGTERM (ServiceHost waits for them), parses the
// flags and reads the security flags, before any file is opened.
absl::StatusOr<ServerSecurityOptions> ParseServiceFlags(int argc, char** argv);

// Logs `event` with the error; returns main's exit status, 1.
int FailedStart(absl::string_view event, const absl::Status& status);

// The same for a store that could not be opened at `spec`: a PostgreSQL
// URL is logged as "postgresql", since it names its host and user.
int FailedStoreOpen(absl::string_view event, absl::string_view spec,
                    const absl::Status& status);

// Starts `host` on `listen` (and on the metrics flags' address; the bound
// port is written to --port_file if set), serves until SIGINT or SIGTERM,
// then runs `on_signal` and drains in-flight calls for two seconds.
// Returns main's exit status.
int ServeUntilTerminated(ServiceHost& host, const std::string& listen,
                         const ServerSecurityOptions& security,
                         const std::function<void()>& on_signal = nullptr);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_SERVICE_MAIN_H_
