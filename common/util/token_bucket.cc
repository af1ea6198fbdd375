#include "common/util/token_bucket.h"

#include <algorithm>

namespace taaco {

TokenBucket::TokenBucket(double rate, double burst, Clock::time_point now)
    : rate_(rate), burst_(std::max(burst, 1.0)), tokens_(burst_), last_(now) {}

void TokenBucket::Refill(Clock::time_point now) {
  if (now <= last_) return;
  const double seconds = std::chrono::duration<double>(now - last_).count();
  tokens_ = std::min(burst_, tokens_ + seconds * rate_);
  last_ = now;
}

TokenBucket::Clock::duration TokenBucket::TryTake(double tokens,
                                                  Clock::time_point now) {
  Refill(now);
  // A request larger than the burst is granted from a full bucket and
  // leaves it in debt, so that it is possible at all and still paid for.
  const double needed = std::min(tokens, burst_);
  if (needed <= tokens_) {
    tokens_ -= tokens;
    return Clock::duration::zero();
  }
  const double missing = needed - tokens_;
  const double seconds = rate_ > 0 ? std::max(missing, 0.0) / rate_ : 3600.0;
  return std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(std::max(seconds, 1e-3)));
}

KeyedTokenBuckets::KeyedTokenBuckets(double rate, double burst, size_t max_keys)
    : rate_(rate), burst_(burst), buckets_(max_keys) {}

TokenBucket::Clock::duration KeyedTokenBuckets::TryTake(absl::string_view key,
                                                        double tokens) {
  const TokenBucket::Clock::time_point now = TokenBucket::Clock::now();
  const std::string owned(key);
  absl::MutexLock lock(&mutex_);
  TokenBucket* bucket = buckets_.Find(owned);
  if (bucket == nullptr) {
    bucket = &buckets_.Put(owned, TokenBucket(rate_, burst_, now));
  }
  return bucket->TryTake(tokens, now);
}

}  // namespace taaco
