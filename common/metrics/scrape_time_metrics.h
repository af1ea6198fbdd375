#ifndef TAACO_COMMON_METRICS_SCRAPE_TIME_METRICS_H_
#define TAACO_COMMON_METRICS_SCRAPE_TIME_METRICS_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "prometheus/collectable.h"
#include "prometheus/labels.h"
#include "prometheus/metric_type.h"

namespace taaco::metrics {

// Metrics read when Prometheus scrapes, from a function: values a service
// already keeps (resident models, outbox rows, cache counters), so that
// they are never kept twice or drift apart.
class ScrapeTimeMetrics final : public prometheus::Collectable {
 public:
  // Removes its metric when destroyed: whatever `read` reads must outlive
  // the handle.
  class Handle {
   public:
    Handle() = default;
    Handle(Handle&& other) noexcept { *this = std::move(other); }
    Handle& operator=(Handle&& other) noexcept;
    ~Handle();

   private:
    friend class ScrapeTimeMetrics;
    Handle(ScrapeTimeMetrics* owner, uint64_t id) : owner_(owner), id_(id) {}
    ScrapeTimeMetrics* owner_ = nullptr;
    uint64_t id_ = 0;
  };

  // The process's instance, served with the registry.
  static std::shared_ptr<ScrapeTimeMetrics> Get();

  // `type` is gauge or counter. Metrics of one name share its help.
  [[nodiscard]] Handle Add(std::string name, std::string help,
                           prometheus::MetricType type,
                           prometheus::Labels labels,
                           std::function<double()> read);

  std::vector<prometheus::MetricFamily> Collect() const override;

 private:
  struct Entry {
    uint64_t id;
    std::string name;
    std::string help;
    prometheus::MetricType type;
    prometheus::Labels labels;
    std::function<double()> read;
  };
  void Remove(uint64_t id);

  mutable absl::Mutex mutex_;
  uint64_t next_id_ ABSL_GUARDED_BY(mutex_) = 1;
  std::vector<Entry> entries_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco::metrics

#endif  // TAACO_COMMON_METRICS_SCRAPE_TIME_METRICS_H_
