#include "common/metrics/scrape_time_metrics.h"

#include <algorithm>
#include <map>
#include <utility>

#include "prometheus/metric_family.h"

namespace taaco::metrics {

ScrapeTimeMetrics::Handle& ScrapeTimeMetrics::Handle::operator=(
    Handle&& other) noexcept {
  if (this != &other) {
    if (owner_ != nullptr) owner_->Remove(id_);
    owner_ = std::exchange(other.owner_, nullptr);
    id_ = std::exchange(other.id_, 0);
  }
  return *this;
}

ScrapeTimeMetrics::Handle::~Handle() {
  if (owner_ != nullptr) owner_->Remove(id_);
}

std::shared_ptr<ScrapeTimeMetrics> ScrapeTimeMetrics::Get() {
  static auto* instance = new std::shared_ptr<ScrapeTimeMetrics>(
      std::make_shared<ScrapeTimeMetrics>());
  return *instance;
}

ScrapeTimeMetrics::Handle ScrapeTimeMetrics::Add(std::string name,
                                                 std::string help,
                                                 prometheus::MetricType type,
                                                 prometheus::Labels labels,
                                                 std::function<double()> read) {
  absl::MutexLock lock(&mutex_);
  const uint64_t id = next_id_++;
  entries_.push_back({id, std::move(name), std::move(help), type,
                      std::move(labels), std::move(read)});
  return Handle(this, id);
}

void ScrapeTimeMetrics::Remove(uint64_t id) {
  absl::MutexLock lock(&mutex_);
  entries_.erase(std::remove_if(entries_.begin(), entries_.end(),
                                [id](const Entry& e) { return e.id == id; }),
                 entries_.end());
}

std::vector<prometheus::MetricFamily> ScrapeTimeMetrics::Collect() const {
  // Held while reading: a Handle's destructor waits for a scrape in
  // progress, so `read` never runs on what its owner already destroyed.
  absl::MutexLock lock(&mutex_);
  std::map<std::string, prometheus::MetricFamily> families;
  for (const Entry& entry : entries_) {
    prometheus::MetricFamily& family = families[entry.name];
    family.name = entry.name;
    family.help = entry.help;
    family.type = entry.type;
    prometheus::ClientMetric metric;
    for (const auto& [label, value] : entry.labels) {
      metric.label.push_back({label, value});
    }
    const double value = entry.read();
    if (entry.type == prometheus::MetricType::Counter) {
      metric.counter.value = value;
    } else {
      metric.gauge.value = value;
    }
    family.metric.push_back(std::move(metric));
  }
  std::vector<prometheus::MetricFamily> out;
  for (auto& [unused_name, family] : families) out.push_back(std::move(family));
  return out;
}

}  // namespace taaco::metrics
