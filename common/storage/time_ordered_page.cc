#include "common/storage/time_ordered_page.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace taaco {
namespace {

// The ids these pages are of are made by the services (RandomId,
// TimeOrderedId) and are shorter: anything longer was not a token of ours.
constexpr size_t kMaxIdBytes = 64;

}  // namespace

std::string PageToken(const PagePosition& position) {
  return absl::StrCat(position.unix_ms, ".", position.id);
}

absl::StatusOr<PagePosition> ParsePageToken(absl::string_view token) {
  const size_t dot = token.find('.');
  PagePosition position;
  if (dot == absl::string_view::npos ||
      !absl::SimpleAtoi(token.substr(0, dot), &position.unix_ms) ||
      dot + 1 == token.size() || token.size() - dot - 1 > kMaxIdBytes) {
    return absl::InvalidArgumentError(
        "page_token: not a token from a previous response");
  }
  position.id = std::string(token.substr(dot + 1));
  return position;
}

}  // namespace taaco
