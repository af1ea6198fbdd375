#ifndef TAACO_COMMON_UTIL_FILE_CONTENTS_H_
#define TAACO_COMMON_UTIL_FILE_CONTENTS_H_

#include <string>

#include "absl/status/statusor.h"

namespace taaco {

// Reads a whole file: NOT_FOUND if it cannot be opened.
absl::StatusOr<std::string> ReadFileToString(const std::string& path);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_FILE_CONTENTS_H_
