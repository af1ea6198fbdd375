#ifndef TAACO_COMMON_UTIL_DATA_DIR_H_
#define TAACO_COMMON_UTIL_DATA_DIR_H_

#include <string>

namespace taaco {

// Where the public TAACo dataset lives: `flag_value` if non-empty, else the
// TAACO_DATA_DIR environment variable, else "../shared/taaco-data".
std::string ResolveDataDir(const std::string& flag_value);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_DATA_DIR_H_
