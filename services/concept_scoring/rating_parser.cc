#include "services/concept_scoring/rating_parser.h"

#include <cctype>
#include <initializer_list>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"

namespace taaco {
namespace {

struct NumberAt {
  int value;
  size_t begin;
  size_t end;
};

// Every maximal run of digits (with an optional decimal part, which rules a
// number out: ratings are integers) in `text`.
std::vector<NumberAt> FindIntegers(const std::string& text) {
  std::vector<NumberAt> numbers;
  size_t i = 0;
  while (i < text.size()) {
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) {
      ++i;
      continue;
    }
    const size_t begin = i;
    while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])))
      ++i;
    const bool decimal = i + 1 < text.size() && text[i] == '.' &&
                         std::isdigit(static_cast<unsigned char>(text[i + 1]));
    if (decimal) {
      while (
          i < text.size() &&
          (text[i] == '.' || std::isdigit(static_cast<unsigned char>(text[i]))))
        ++i;
      continue;
    }
    if (i - begin <= 3) {
      numbers.push_back({std::stoi(text.substr(begin, i - begin)), begin, i});
    }
  }
  return numbers;
}

bool InRange(int value) { return value >= 1 && value <= 10; }

// True if `text` right after `pos` reads as one of `joins` and then 10,
// with spaces around the join allowed: "/10", " out of 10", " to 10".
bool FollowedByTen(const std::string& text, size_t pos,
                   std::initializer_list<absl::string_view> joins) {
  size_t i = pos;
  while (i < text.size() && text[i] == ' ') ++i;
  const absl::string_view rest = absl::string_view(text).substr(i);
  for (absl::string_view join : joins) {
    if (!absl::StartsWith(rest, join)) continue;
    i += join.size();
    while (i < text.size() && text[i] == ' ') ++i;
    return text.compare(i, 2, "10") == 0;
  }
  return false;
}

// True if `text` right after `pos` reads like "/10" or " out of 10".
bool FollowedByOutOfTen(const std::string& text, size_t pos) {
  return FollowedByTen(text, pos, {"/", "out of"});
}

// True if the text just before `pos` ends with a rating cue ("rating:",
// "rate it a", "score of", ...), ignoring spaces, '*' and ':'. Looks only
// at the few characters before `pos`, so that a reply full of numbers
// costs time linear in its length.
bool PrecededByCue(absl::string_view text, size_t pos) {
  size_t end = pos;
  while (end > 0 && (text[end - 1] == ' ' || text[end - 1] == '*' ||
                     text[end - 1] == ':' || text[end - 1] == '='))
    --end;
  const absl::string_view head = text.substr(0, end);
  for (absl::string_view cue :
       {"rating", "rate", "rated", "score", "rate it", "rate it a", "rate this",
        "rate this a", "score of", "rating of", "rating is", "score is",
        "answer", "answer is", "a"}) {
    if (!absl::EndsWith(head, cue)) continue;
    // "a" alone is only a cue after "rate it"/"give it" phrasing, looked for
    // in the few words before it.
    if (cue == "a") {
      const absl::string_view before =
          head.substr(head.size() > 64 ? head.size() - 64 : 0);
      if (!absl::StrContains(before, "rat") &&
          !absl::StrContains(before, "give"))
        continue;
    }
    return true;
  }
  return false;
}

// True if the text right after `pos` restates the scale's end: " to 10",
// "-10", " - 10".
bool FollowedByScaleEnd(const std::string& text, size_t pos) {
  return FollowedByTen(text, pos, {"to", "-"});
}

}  // namespace

std::optional<int> ParseRating(absl::string_view answer) {
  const std::string text = absl::AsciiStrToLower(answer);
  const std::vector<NumberAt> numbers = FindIntegers(text);
  // Strongest evidence first: "x/10" or "x out of 10".
  for (const NumberAt& n : numbers) {
    if (InRange(n.value) && FollowedByOutOfTen(text, n.end)) return n.value;
  }
  // Then a number introduced by a rating cue.
  for (const NumberAt& n : numbers) {
    if (InRange(n.value) && PrecededByCue(text, n.begin)) return n.value;
  }
  // Otherwise only an unambiguous answer: every in-range number agrees and
  // no out-of-range number competes ("10" in "1 to 10" is discounted when the
  // scale is restated).
  std::optional<int> only;
  for (const NumberAt& n : numbers) {
    const bool scale_mention = n.value == 10 && n.begin >= 3 &&
                               (text.compare(n.begin - 3, 3, "to ") == 0 ||
                                text.compare(n.begin - 2, 2, "- ") == 0 ||
                                text.compare(n.begin - 1, 1, "-") == 0);
    const bool scale_start = n.value == 1 && FollowedByScaleEnd(text, n.end);
    if (scale_mention || scale_start) continue;
    if (!InRange(n.value)) return std::nullopt;
    if (only.has_value() && *only != n.value) return std::nullopt;
    only = n.value;
  }
  return only;
}

}  // namespace taaco
