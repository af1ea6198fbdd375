#include "common/util/text_normalization.h"

#include "absl/strings/ascii.h"

namespace taaco {

std::string NormalizeText(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  AppendNormalizedText(text, out);
  return out;
}

void AppendNormalizedText(absl::string_view text, std::string& out) {
  const size_t start = out.size();
  bool pending_space = false;
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    // absl's ASCII helpers: table lookups, not locale calls (this runs for
    // every concept pair of every Predict).
    if (absl::ascii_isspace(u)) {
      pending_space = out.size() > start;
      continue;
    }
    if (pending_space) out += ' ';
    pending_space = false;
    out += absl::ascii_tolower(u);
  }
}

}  // namespace taaco
