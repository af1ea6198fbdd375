#ifndef TAACO_COMMON_UTIL_WATCHED_FILE_H_
#define TAACO_COMMON_UTIL_WATCHED_FILE_H_

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "common/util/monotonic_clock.h"

namespace taaco {

// A small file that an operator may replace while the process runs (a
// token, a revocation list): its contents are read again once its
// modification time or size changed, looked at no more often than
// `min_interval` so that a per-call check costs a clock read. Not
// thread-safe: callers hold their own lock.
class WatchedFile {
 public:
  explicit WatchedFile(
      std::string path,
      std::chrono::milliseconds min_interval = std::chrono::seconds(1),
      const MonotonicClock& clock = MonotonicClock::Real())
      : path_(std::move(path)), min_interval_(min_interval), clock_(clock) {}

  // The new contents if the file changed since it was last read (the
  // first call reads it), nullopt if it did not, was not looked at this
  // time, or cannot be read (a missing file keeps what was read before).
  std::optional<std::string> ReadIfChanged();

  const std::string& path() const { return path_; }

 private:
  const std::string path_;
  const std::chrono::milliseconds min_interval_;
  const MonotonicClock& clock_;
  std::optional<MonotonicClock::TimePoint> next_check_;
  int64_t modified_ns_ = -1;
  int64_t size_ = -1;
  int64_t inode_ = -1;
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_WATCHED_FILE_H_
