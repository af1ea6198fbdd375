#include "common/util/port_file.h"

#include <cstdio>
#include <fstream>

namespace taaco {

absl::Status WritePortFile(const std::string& path, int port) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << port << "\n";
    if (!out) return absl::InternalError("cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    return absl::InternalError("cannot rename to " + path);
  }
  return absl::OkStatus();
}

}  // namespace taaco
