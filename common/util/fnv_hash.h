#ifndef TAACO_COMMON_UTIL_FNV_HASH_H_
#define TAACO_COMMON_UTIL_FNV_HASH_H_

#include <cstdint>

#include "absl/strings/string_view.h"

namespace taaco {

// 64-bit FNV-1a of `bytes`, seeded with `salt`: stable across runs,
// platforms and versions (model checksums, import request ids, embedding
// buckets depend on that).
uint64_t Fnv1a64(absl::string_view bytes, uint64_t salt = 0);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_FNV_HASH_H_
