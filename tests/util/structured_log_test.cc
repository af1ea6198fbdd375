// Log lines are JSON objects; a flood of one warning is cut to a burst and
// one line a second, and the next line written says how many were left
// out; info lines are never dropped.
#include "common/util/structured_log.h"

#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/time/clock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace taaco {
namespace {

std::vector<nlohmann::json> Lines(const std::string& text) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json parsed = nlohmann::json::parse(line, nullptr, false);
    EXPECT_FALSE(parsed.is_discarded()) << line;
    lines.push_back(std::move(parsed));
  }
  return lines;
}

TEST(StructuredLogTest, RepeatedWarningsAreCutAndCounted) {
  ::testing::internal::CaptureStderr();
  for (int i = 0; i < 1000; ++i) {
    Log(LogLevel::kWarning, "flood_test", {{"error", "personalization down"}});
  }
  for (int i = 0; i < 100; ++i) Log(LogLevel::kInfo, "info_test", {});
  std::vector<nlohmann::json> lines =
      Lines(::testing::internal::GetCapturedStderr());
  int floods = 0, infos = 0;
  for (const nlohmann::json& line : lines) {
    if (line["event"] == "flood_test") ++floods;
    if (line["event"] == "info_test") ++infos;
  }
  EXPECT_LE(floods, 22);  // the burst, and a refill while it ran
  EXPECT_GE(floods, 20);
  EXPECT_EQ(infos, 100);

  // A second later the event may be written again, and says what was
  // dropped meanwhile.
  absl::SleepFor(absl::Milliseconds(1100));
  ::testing::internal::CaptureStderr();
  Log(LogLevel::kWarning, "flood_test", {{"error", "personalization down"}});
  lines = Lines(::testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_TRUE(lines[0].contains("suppressed"));
  EXPECT_EQ(std::stoi(lines[0]["suppressed"].get<std::string>()),
            1000 - floods);
  // Other events have budgets of their own.
  ::testing::internal::CaptureStderr();
  Log(LogLevel::kError, "another_event_test", {});
  lines = Lines(::testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_FALSE(lines[0].contains("suppressed"));
}

TEST(StructuredLogTest, ValuesAreEscapedIntoValidJson) {
  ::testing::internal::CaptureStderr();
  Log(LogLevel::kInfo, "escape_test",
      {{"text", "quote \" backslash \\ newline \n tab \t bell \a"}});
  const std::vector<nlohmann::json> lines =
      Lines(::testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0]["text"],
            "quote \" backslash \\ newline \n tab \t bell \a");
  EXPECT_TRUE(lines[0].contains("ts"));
  EXPECT_EQ(lines[0]["level"], "info");
}

}  // namespace
}  // namespace taaco
