#ifndef TAACO_COMMON_UTIL_MONOTONIC_CLOCK_H_
#define TAACO_COMMON_UTIL_MONOTONIC_CLOCK_H_

#include <atomic>
#include <chrono>

namespace taaco {

// The time schedulers decide by: monotonic, so that a wall-clock step (NTP,
// an operator) neither fires every pending retry at once nor stalls them.
// A fake one lets tests step time without sleeping.
class MonotonicClock {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;
  using Duration = std::chrono::steady_clock::duration;

  virtual ~MonotonicClock() = default;
  virtual TimePoint Now() const = 0;

  // std::chrono::steady_clock.
  static const MonotonicClock& Real();
};

// A clock that moves only when told to. Thread-safe.
class FakeMonotonicClock final : public MonotonicClock {
 public:
  TimePoint Now() const override { return TimePoint(Duration(ticks_.load())); }
  void Advance(Duration by) { ticks_.fetch_add(by.count()); }

 private:
  std::atomic<Duration::rep> ticks_{Duration(std::chrono::hours(1)).count()};
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_MONOTONIC_CLOCK_H_
