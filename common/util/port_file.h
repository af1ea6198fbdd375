#ifndef TAACO_COMMON_UTIL_PORT_FILE_H_
#define TAACO_COMMON_UTIL_PORT_FILE_H_

#include <string>

#include "absl/status/status.h"

namespace taaco {

// Writes `port` and a newline to `path` through a temporary file and a
// rename, so that a reader (a test, scripts/run) waiting for the file never
// sees a partial number.
absl::Status WritePortFile(const std::string& path, int port);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_PORT_FILE_H_
