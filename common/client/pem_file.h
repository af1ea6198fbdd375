#ifndef TAACO_COMMON_CLIENT_PEM_FILE_H_
#define TAACO_COMMON_CLIENT_PEM_FILE_H_

#include <string>

#include "absl/status/statusor.h"

namespace taaco {

// The text of a PEM file given by --`flag`: INVALID_ARGUMENT naming the
// flag and path if it cannot be read or holds no PEM block.
absl::StatusOr<std::string> ReadPemFile(const std::string& path,
                                        const char* flag);

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_PEM_FILE_H_
