#ifndef TAACO_COMMON_UTIL_TOKEN_BUCKET_H_
#define TAACO_COMMON_UTIL_TOKEN_BUCKET_H_

#include <chrono>
#include <cstddef>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "common/util/lru_map.h"

namespace taaco {

// A rate limit: `rate` tokens a second, at most `burst` saved up. Time is
// the monotonic clock, so a wall-clock jump neither empties nor refills it.
// Not thread-safe (owners lock; KeyedTokenBuckets below does).
class TokenBucket {
 public:
  using Clock = std::chrono::steady_clock;

  TokenBucket(double rate, double burst, Clock::time_point now);

  // Takes `tokens` and returns zero if there are that many (a request
  // larger than the burst needs a full bucket and leaves it in debt);
  // otherwise takes none and returns how long until there will be.
  Clock::duration TryTake(double tokens, Clock::time_point now);

 private:
  void Refill(Clock::time_point now);

  double rate_;
  double burst_;
  double tokens_;
  Clock::time_point last_;
};

// One TokenBucket per key (a caller), for at most `max_keys` keys: the least
// recently seen key is forgotten (it starts again with a full bucket), so
// callers naming ever new keys cannot grow it. Thread-safe.
class KeyedTokenBuckets {
 public:
  KeyedTokenBuckets(double rate, double burst, size_t max_keys);

  // As TokenBucket::TryTake, for `key`'s bucket.
  TokenBucket::Clock::duration TryTake(absl::string_view key, double tokens);

 private:
  const double rate_;
  const double burst_;
  absl::Mutex mutex_;
  LruMap<std::string, TokenBucket> buckets_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_TOKEN_BUCKET_H_
