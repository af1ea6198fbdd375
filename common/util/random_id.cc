#include "common/util/random_id.h"

#include <openssl/rand.h>

#include <cstdint>
#include <random>

#include "absl/random/random.h"
#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace taaco {

namespace {

template <size_t N>
void RandomBytes(unsigned char (&bytes)[N]) {
  if (RAND_bytes(bytes, N) != 1) {
    // OpenSSL's generator failing is exceptional; the OS's is the fallback.
    std::random_device device;
    for (unsigned char& byte : bytes)
      byte = static_cast<unsigned char>(device());
  }
}

std::string Hex(const unsigned char* bytes, size_t size) {
  return absl::BytesToHexString(
      absl::string_view(reinterpret_cast<const char*>(bytes), size));
}

}  // namespace

void AssignTimeOrderedId(absl::string_view prefix, int64_t unix_ms,
                         std::string& id) {
  // Made on every answered Predict: a per-thread generator (seeded from
  // the OS) rather than OpenSSL's shared one.
  thread_local absl::BitGen generator;
  id.clear();
  absl::StrAppend(
      &id, prefix, absl::Hex(unix_ms, absl::kZeroPad12),
      absl::Hex(absl::Uniform<uint64_t>(generator), absl::kZeroPad16));
}

std::string TimeOrderedId(absl::string_view prefix, int64_t unix_ms) {
  std::string id;
  AssignTimeOrderedId(prefix, unix_ms, id);
  return id;
}

std::optional<int64_t> TimeOfOrderedId(absl::string_view prefix,
                                       absl::string_view id) {
  constexpr size_t kTimeDigits = 12;
  constexpr size_t kRandomDigits = 16;
  if (id.size() != prefix.size() + kTimeDigits + kRandomDigits ||
      !absl::StartsWith(id, prefix)) {
    return std::nullopt;
  }
  for (const char c : id.substr(prefix.size())) {
    if (!absl::ascii_isxdigit(c) || absl::ascii_isupper(c)) return std::nullopt;
  }
  int64_t unix_ms = 0;
  for (const char c : id.substr(prefix.size(), kTimeDigits)) {
    unix_ms = unix_ms * 16 + (absl::ascii_isdigit(c) ? c - '0' : c - 'a' + 10);
  }
  return unix_ms;
}

std::string RandomId(absl::string_view prefix) {
  unsigned char bytes[16];
  RandomBytes(bytes);
  return absl::StrCat(prefix, Hex(bytes, sizeof bytes));
}

}  // namespace taaco
