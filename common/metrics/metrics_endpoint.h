#ifndef TAACO_COMMON_METRICS_METRICS_ENDPOINT_H_
#define TAACO_COMMON_METRICS_METRICS_ENDPOINT_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace prometheus {
class Exposer;
}

namespace taaco::metrics {

// Serves the process's metrics (the registry and the scrape-time metrics)
// as Prometheus text on http://HOST:PORT/metrics. Plain HTTP: the metrics
// hold no personal data, and scrapers expect it; bind it to an address
// only the monitoring network reaches.
class MetricsEndpoint {
 public:
  // Connections served at once, and how long one may take to send its
  // request before it is closed.
  static constexpr int kMetricsWorkers = 32;
  static constexpr absl::Duration kMetricsRequestTimeout = absl::Seconds(2);

  // `listen` is HOST:PORT (port 0 picks a free one). UNAVAILABLE if it
  // cannot be bound.
  static absl::StatusOr<std::unique_ptr<MetricsEndpoint>> Start(
      const std::string& listen);
  ~MetricsEndpoint();

  int port() const { return port_; }

 private:
  MetricsEndpoint(std::unique_ptr<prometheus::Exposer> exposer, int port);
  std::unique_ptr<prometheus::Exposer> exposer_;
  int port_;
};

// The --metrics_listen flag every service defines: empty serves no metrics.
std::string MetricsListenFromFlags();

}  // namespace taaco::metrics

#endif  // TAACO_COMMON_METRICS_METRICS_ENDPOINT_H_
