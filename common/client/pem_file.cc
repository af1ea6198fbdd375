#include "common/client/pem_file.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/util/file_contents.h"

namespace taaco {

absl::StatusOr<std::string> ReadPemFile(const std::string& path,
                                        const char* flag) {
  absl::StatusOr<std::string> text = ReadFileToString(path);
  if (!text.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", flag, "=", path, ": cannot be read"));
  }
  if (!absl::StrContains(*text, "-----BEGIN ")) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", flag, "=", path, ": not a PEM file"));
  }
  return text;
}

}  // namespace taaco
