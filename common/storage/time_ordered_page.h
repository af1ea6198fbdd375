#ifndef TAACO_COMMON_STORAGE_TIME_ORDERED_PAGE_H_
#define TAACO_COMMON_STORAGE_TIME_ORDERED_PAGE_H_

#include <cstdint>
#include <limits>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace taaco {

// Where a newest-first listing of time-stamped rows with unique ids
// continues: after the row (time, id), in (time, id) order descending, so
// that rows written meanwhile neither repeat nor get skipped.
struct PagePosition {
  int64_t unix_ms = std::numeric_limits<int64_t>::max();
  std::string id;  // empty: from the newest
};

// The page token of a position, and back. INVALID_ARGUMENT naming
// page_token for anything not made by PageToken.
std::string PageToken(const PagePosition& position);
absl::StatusOr<PagePosition> ParsePageToken(absl::string_view token);

// A time window [start_unix_ms, end_unix_ms).
struct TimeWindow {
  int64_t start_unix_ms = std::numeric_limits<int64_t>::min();
  int64_t end_unix_ms = std::numeric_limits<int64_t>::max();
};

}  // namespace taaco

#endif  // TAACO_COMMON_STORAGE_TIME_ORDERED_PAGE_H_
