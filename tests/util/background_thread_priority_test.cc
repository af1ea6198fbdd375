// A background thread's lowered priority: its nice value, and its time
// slice where the kernel reports one (/proc/thread-self/sched, Linux 6.12
// and later).
#include "common/util/background_thread_priority.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

int ThisThreadsNice() {
  return getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
}

// The calling thread's slice in nanoseconds, if the kernel reports it.
std::optional<int64_t> ThisThreadsSlice() {
  std::ifstream sched("/proc/thread-self/sched");
  std::string line;
  while (std::getline(sched, line)) {
    if (!absl::StartsWith(line, "se.slice")) continue;
    const std::vector<std::string> parts = absl::StrSplit(line, ':');
    int64_t slice = 0;
    if (parts.size() == 2 &&
        absl::SimpleAtoi(absl::StripAsciiWhitespace(parts[1]), &slice)) {
      return slice;
    }
  }
  return std::nullopt;
}

TEST(BackgroundThreadPriorityTest, RaisesNiceAndSetsTheSliceOfThisThreadOnly) {
  const int process_nice = ThisThreadsNice();
  std::thread([&] {
    ASSERT_TRUE(LowerThisThreadsPriority(5, absl::Microseconds(500)).ok());
    EXPECT_EQ(ThisThreadsNice(), std::min(19, process_nice + 5));
    if (const std::optional<int64_t> slice = ThisThreadsSlice()) {
      EXPECT_EQ(*slice, 500'000);
    }
    // Clamped: nice at most 19, the slice within the kernel's 0.1-100 ms.
    ASSERT_TRUE(LowerThisThreadsPriority(40, absl::Nanoseconds(1)).ok());
    EXPECT_EQ(ThisThreadsNice(), 19);
    if (const std::optional<int64_t> slice = ThisThreadsSlice()) {
      EXPECT_EQ(*slice, 100'000);
    }
  }).join();
  EXPECT_EQ(ThisThreadsNice(), process_nice);
}

}  // namespace
}  // namespace taaco
