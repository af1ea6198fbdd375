#include "common/util/printable_excerpt.h"

#include "gtest/gtest.h"

namespace taaco {
namespace {

bool IsValidUtf8(const std::string& text) {
  return PrintableExcerpt(text, text.size() + 3) == text;
}

TEST(PrintableExcerptTest, KeepsValidTextAndShortensIt) {
  EXPECT_EQ(PrintableExcerpt("Rating: 7"), "Rating: 7");
  EXPECT_EQ(PrintableExcerpt("caf\xc3\xa9"), "caf\xc3\xa9");
  EXPECT_EQ(PrintableExcerpt("abcdef", 3), "abc...");
  // A multi-byte character is never split by the cut.
  EXPECT_EQ(PrintableExcerpt("ab\xe2\x82\xac", 4), "ab...");
}

TEST(PrintableExcerptTest, EveryMalformedByteBecomesAQuestionMark) {
  EXPECT_EQ(PrintableExcerpt("7\xe2\x82"), "7??");     // cut off
  EXPECT_EQ(PrintableExcerpt("\xff\xfe"), "??");       // never valid
  EXPECT_EQ(PrintableExcerpt("\xc0\xaf"), "??");       // overlong
  EXPECT_EQ(PrintableExcerpt("\xed\xa0\x80"), "???");  // a surrogate
  EXPECT_EQ(PrintableExcerpt("a\x01"
                             "b\x7f"),
            "a?b?");  // control bytes
  EXPECT_EQ(PrintableExcerpt("line\nnext"), "line\nnext");
  for (int byte = 0; byte < 256; ++byte) {
    const std::string text(1, static_cast<char>(byte));
    EXPECT_TRUE(IsValidUtf8(PrintableExcerpt(text))) << byte;
  }
}

}  // namespace
}  // namespace taaco
