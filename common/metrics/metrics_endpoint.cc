#include "common/metrics/metrics_endpoint.h"

#include <exception>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/metrics/metrics_registry.h"
#include "common/metrics/scrape_time_metrics.h"
#include "prometheus/exposer.h"

ABSL_FLAG(std::string, metrics_listen, "",
          "HOST:PORT serving Prometheus metrics at /metrics (plain HTTP, no "
          "personal data); empty: none");

namespace taaco::metrics {

absl::StatusOr<std::unique_ptr<MetricsEndpoint>> MetricsEndpoint::Start(
    const std::string& listen) {
  std::unique_ptr<prometheus::Exposer> exposer;
  try {
    // A civetweb worker is held by a connection until its request arrives
    // or the request timeout passes: enough workers that idle connections
    // (a port scan, a stuck client) leave one free for the scraper, and a
    // short timeout that hands them back. Keep-alive stays off.
    exposer = std::make_unique<prometheus::Exposer>(std::vector<std::string>{
        "listening_ports", listen, "num_threads",
        std::to_string(kMetricsWorkers), "request_timeout_ms",
        std::to_string(absl::ToInt64Milliseconds(kMetricsRequestTimeout)),
        "enable_keep_alive", "no"});
  } catch (const std::exception& error) {
    return absl::UnavailableError(
        absl::StrCat("metrics: cannot listen on ", listen, ": ", error.what()));
  }
  exposer->RegisterCollectable(Registry());
  exposer->RegisterCollectable(ScrapeTimeMetrics::Get());
  const std::vector<int> ports = exposer->GetListeningPorts();
  const int port = ports.empty() ? 0 : ports.front();
  return std::unique_ptr<MetricsEndpoint>(
      new MetricsEndpoint(std::move(exposer), port));
}

MetricsEndpoint::MetricsEndpoint(std::unique_ptr<prometheus::Exposer> exposer,
                                 int port)
    : exposer_(std::move(exposer)), port_(port) {}

MetricsEndpoint::~MetricsEndpoint() = default;

std::string MetricsListenFromFlags() {
  return absl::GetFlag(FLAGS_metrics_listen);
}

}  // namespace taaco::metrics
