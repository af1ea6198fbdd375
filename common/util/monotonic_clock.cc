#include "common/util/monotonic_clock.h"

namespace taaco {
namespace {

class SteadyClock final : public MonotonicClock {
 public:
  TimePoint Now() const override { return std::chrono::steady_clock::now(); }
};

}  // namespace

const MonotonicClock& MonotonicClock::Real() {
  static const SteadyClock* clock = new SteadyClock();
  return *clock;
}

}  // namespace taaco
