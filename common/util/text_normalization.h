#ifndef TAACO_COMMON_UTIL_TEXT_NORMALIZATION_H_
#define TAACO_COMMON_UTIL_TEXT_NORMALIZATION_H_

#include <string>

#include "absl/strings/string_view.h"

namespace taaco {

// Trimmed, ASCII lower-cased, inner whitespace runs collapsed to one space.
// Components and concepts are matched in this form everywhere, so that
// "Coffee  Mug " and "coffee mug" are the same item.
std::string NormalizeText(absl::string_view text);
// Appends NormalizeText(text) to `out`, for keys built in a reused buffer.
void AppendNormalizedText(absl::string_view text, std::string& out);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_TEXT_NORMALIZATION_H_
