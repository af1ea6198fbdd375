#ifndef TAACO_COMMON_METRICS_METRICS_REGISTRY_H_
#define TAACO_COMMON_METRICS_METRICS_REGISTRY_H_

#include <memory>
#include <string>
#include <vector>

#include "prometheus/counter.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/labels.h"
#include "prometheus/registry.h"

// The process's Prometheus metrics. Labels never carry a user id or any
// other personal data: a metric is about the service, not about whom it
// served.
namespace taaco::metrics {

// Every metric of the process is registered here; MetricsEndpoint serves
// it.
std::shared_ptr<prometheus::Registry> Registry();

// The metric of that name and labels, created at the first call (later
// calls with the same name and labels return the same one).
prometheus::Counter& Counter(const std::string& name, const std::string& help,
                             const prometheus::Labels& labels = {});
prometheus::Gauge& Gauge(const std::string& name, const std::string& help,
                         const prometheus::Labels& labels = {});
prometheus::Histogram& Histogram(const std::string& name,
                                 const std::string& help,
                                 const std::vector<double>& buckets,
                                 const prometheus::Labels& labels = {});

// Bucket bounds in seconds: from 50 µs to 10 s (requests), from 10 ms to
// 30 min (trainings).
const std::vector<double>& LatencyBuckets();
const std::vector<double>& TrainingBuckets();

}  // namespace taaco::metrics

#endif  // TAACO_COMMON_METRICS_METRICS_REGISTRY_H_
