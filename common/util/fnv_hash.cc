#include "common/util/fnv_hash.h"

namespace taaco {

uint64_t Fnv1a64(absl::string_view bytes, uint64_t salt) {
  uint64_t hash = 1469598103934665603ULL ^ salt;
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 1099511628211ULL;
  }
  return hash;
}

}  // namespace taaco
