#include "common/util/printable_excerpt.h"

#include <algorithm>
#include <cstdint>

namespace taaco {
namespace {

// The length of the valid UTF-8 sequence at the start of `text`, or 0.
size_t ValidSequence(absl::string_view text) {
  const auto byte = [&](size_t i) { return static_cast<uint8_t>(text[i]); };
  const uint8_t lead = byte(0);
  size_t length;
  uint32_t min;
  if (lead < 0x80) return 1;
  if ((lead & 0xe0) == 0xc0) {
    length = 2;
    min = 0x80;
  } else if ((lead & 0xf0) == 0xe0) {
    length = 3;
    min = 0x800;
  } else if ((lead & 0xf8) == 0xf0) {
    length = 4;
    min = 0x10000;
  } else {
    return 0;
  }
  if (text.size() < length) return 0;
  uint32_t code = lead & (0x7f >> length);
  for (size_t i = 1; i < length; ++i) {
    if ((byte(i) & 0xc0) != 0x80) return 0;
    code = (code << 6) | (byte(i) & 0x3f);
  }
  // Overlong forms, surrogates and values past U+10FFFF are not UTF-8.
  if (code < min || code > 0x10ffff || (code >= 0xd800 && code <= 0xdfff)) {
    return 0;
  }
  return length;
}

}  // namespace

std::string PrintableExcerpt(absl::string_view text, size_t max_bytes) {
  std::string out;
  out.reserve(std::min(text.size(), max_bytes) + 3);
  size_t i = 0;
  while (i < text.size()) {
    const size_t length = ValidSequence(text.substr(i));
    const size_t width = length == 0 ? 1 : length;
    if (out.size() + width > max_bytes) {
      out += "...";
      return out;
    }
    const uint8_t c = static_cast<uint8_t>(text[i]);
    if (length == 0 ||
        (length == 1 && (c < 0x20 || c == 0x7f) && c != '\n' && c != '\t')) {
      out += '?';
    } else {
      out.append(text.data() + i, length);
    }
    i += width;
  }
  return out;
}

}  // namespace taaco
