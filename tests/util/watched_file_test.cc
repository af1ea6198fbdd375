#include "common/util/watched_file.h"

#include <cstdio>
#include <fstream>

#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(WatchedFileTest, ReadsOnceThenOnlyWhenChangedAndLookedAt) {
  const std::string path = ::testing::TempDir() + "/watched.txt";
  std::ofstream(path) << "one";
  FakeMonotonicClock clock;
  WatchedFile file(path, std::chrono::seconds(1), clock);
  EXPECT_EQ(file.ReadIfChanged(), "one");
  clock.Advance(std::chrono::seconds(2));
  EXPECT_EQ(file.ReadIfChanged(), std::nullopt);  // unchanged
  // Replaced by rename, as operators and taaco-admin do: noticed at the
  // next look, not before.
  std::ofstream(path + ".new") << "two!";
  std::rename((path + ".new").c_str(), path.c_str());
  EXPECT_EQ(file.ReadIfChanged(), std::nullopt);  // looked at too recently
  clock.Advance(std::chrono::seconds(2));
  EXPECT_EQ(file.ReadIfChanged(), "two!");
  // A file that vanishes keeps what was read (nullopt, no change).
  std::remove(path.c_str());
  clock.Advance(std::chrono::seconds(2));
  EXPECT_EQ(file.ReadIfChanged(), std::nullopt);
}

}  // namespace
}  // namespace taaco
