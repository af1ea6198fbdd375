#include "common/util/random_id.h"

#include <openssl/rand.h>

#include <cstdint>
#include <random>

#include "absl/random/random.h"
#include "absl/strings/escaping.h"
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

std::string TimeOrderedId(absl::string_view prefix, int64_t unix_ms) {
  // Made on every answered Predict: a per-thread generator (seeded from
  // the OS) rather than OpenSSL's shared one.
  thread_local absl::BitGen generator;
  return absl::StrCat(
      prefix, absl::Hex(unix_ms, absl::kZeroPad12),
      absl::Hex(absl::Uniform<uint64_t>(generator), absl::kZeroPad16));
}

std::string RandomId(absl::string_view prefix) {
  unsigned char bytes[16];
  RandomBytes(bytes);
  return absl::StrCat(prefix, Hex(bytes, sizeof bytes));
}

}  // namespace taaco
