#include "common/auth/revocation_list.h"

#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "common/util/structured_log.h"

namespace taaco::auth {

RevocationList::RevocationList(std::string path, const MonotonicClock& clock)
    : enabled_(!path.empty()),
      file_(std::move(path), std::chrono::seconds(1), clock) {}

bool RevocationList::IsRevoked(absl::string_view token_id) {
  if (!enabled_) return false;
  absl::MutexLock lock(&mutex_);
  if (std::optional<std::string> contents = file_.ReadIfChanged()) {
    absl::flat_hash_set<std::string> revoked;
    for (absl::string_view line : absl::StrSplit(*contents, '\n')) {
      const absl::string_view id =
          absl::StripAsciiWhitespace(line.substr(0, line.find('#')));
      if (!id.empty()) revoked.emplace(id);
    }
    revoked_ = std::move(revoked);
    ++loads_;
    Log(LogLevel::kInfo, "revocations_loaded",
        {{"file", file_.path()}, {"tokens", std::to_string(revoked_.size())}});
  }
  return revoked_.contains(token_id);
}

int RevocationList::loads() const {
  absl::MutexLock lock(&mutex_);
  return loads_;
}

}  // namespace taaco::auth
