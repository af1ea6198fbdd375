#ifndef TAACO_COMMON_AUTH_REVOCATION_LIST_H_
#define TAACO_COMMON_AUTH_REVOCATION_LIST_H_

#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "common/util/monotonic_clock.h"
#include "common/util/watched_file.h"

namespace taaco::auth {

// Token ids (`jti`) that are no longer accepted, one per line of a file
// (taaco-admin revoke appends to it; '#' starts a comment). The file is
// read again when it changes (looked at once a second), so a revocation
// takes effect within about a second without a restart. A file that
// cannot be read revokes nothing new and keeps what was read before.
// Thread-safe.
class RevocationList {
 public:
  // An empty path revokes nothing.
  explicit RevocationList(std::string path,
                          const MonotonicClock& clock = MonotonicClock::Real());

  bool IsRevoked(absl::string_view token_id);
  // How many times the file was (re)read, for tests.
  int loads() const;

 private:
  const bool enabled_;
  mutable absl::Mutex mutex_;
  WatchedFile file_ ABSL_GUARDED_BY(mutex_);
  absl::flat_hash_set<std::string> revoked_ ABSL_GUARDED_BY(mutex_);
  int loads_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace taaco::auth

#endif  // TAACO_COMMON_AUTH_REVOCATION_LIST_H_
