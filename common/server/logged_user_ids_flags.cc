#include "common/server/logged_user_ids_flags.h"

#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/util/file_contents.h"
#include "common/util/user_pseudonym.h"

ABSL_FLAG(std::string, log_user_ids, "pseudonym",
          "How logs name users: 'pseudonym' (a keyed hash) or 'plain' (the "
          "ids themselves; for debugging only)");
ABSL_FLAG(std::string, log_pseudonym_key_file, "",
          "Secret key (at least 16 bytes) of the users' log pseudonyms; the "
          "same file on every replica gives matching pseudonyms; empty: a "
          "random key per process");

namespace taaco {

absl::Status ConfigureLoggedUserIdsFromFlags() {
  const std::string mode = absl::GetFlag(FLAGS_log_user_ids);
  if (mode != "pseudonym" && mode != "plain") {
    return absl::InvalidArgumentError(absl::StrCat(
        "--log_user_ids: 'pseudonym' or 'plain', got '", mode, "'"));
  }
  std::string key;
  if (const std::string file = absl::GetFlag(FLAGS_log_pseudonym_key_file);
      !file.empty()) {
    absl::StatusOr<std::string> contents = ReadFileToString(file);
    if (!contents.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--log_pseudonym_key_file: ", contents.status().message()));
    }
    key = *std::move(contents);
    if (key.size() < kMinPseudonymKeyBytes) {
      return absl::InvalidArgumentError(
          absl::StrCat("--log_pseudonym_key_file: at least ",
                       kMinPseudonymKeyBytes, " bytes, got ", key.size()));
    }
  }
  return ConfigureLoggedUserIds(mode == "plain", std::move(key));
}

}  // namespace taaco
