#include "common/metrics/metrics_registry.h"

#include "prometheus/family.h"

namespace taaco::metrics {

std::shared_ptr<prometheus::Registry> Registry() {
  static auto* registry = new std::shared_ptr<prometheus::Registry>(
      std::make_shared<prometheus::Registry>());
  return *registry;
}

prometheus::Counter& Counter(const std::string& name, const std::string& help,
                             const prometheus::Labels& labels) {
  return prometheus::BuildCounter()
      .Name(name)
      .Help(help)
      .Register(*Registry())
      .Add(labels);
}

prometheus::Gauge& Gauge(const std::string& name, const std::string& help,
                         const prometheus::Labels& labels) {
  return prometheus::BuildGauge()
      .Name(name)
      .Help(help)
      .Register(*Registry())
      .Add(labels);
}

prometheus::Histogram& Histogram(const std::string& name,
                                 const std::string& help,
                                 const std::vector<double>& buckets,
                                 const prometheus::Labels& labels) {
  return prometheus::BuildHistogram()
      .Name(name)
      .Help(help)
      .Register(*Registry())
      .Add(labels, buckets);
}

const std::vector<double>& LatencyBuckets() {
  static const auto* buckets = new std::vector<double>{
      50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3,
      50e-3, 0.1,    0.2,    0.5,    1,    2,    5,    10};
  return *buckets;
}

const std::vector<double>& TrainingBuckets() {
  static const auto* buckets = new std::vector<double>{
      0.01, 0.05, 0.1, 0.25, 0.5, 1, 2, 5, 10, 30, 60, 120, 300, 600, 1800};
  return *buckets;
}

}  // namespace taaco::metrics
