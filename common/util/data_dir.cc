#include "common/util/data_dir.h"

#include <cstdlib>

namespace taaco {

std::string ResolveDataDir(const std::string& flag_value) {
  if (!flag_value.empty()) return flag_value;
  if (const char* env = std::getenv("TAACO_DATA_DIR"); env && *env) return env;
  return "../shared/taaco-data";
}

}  // namespace taaco
