#include "common/client/bearer_token_credentials.h"

#include <optional>

#include "absl/base/thread_annotations.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "common/util/structured_log.h"
#include "common/util/watched_file.h"

namespace taaco {
namespace {

// Both plugins are made on one thread and called and freed by gRPC on
// others. gRPC orders that inside its own code, which ThreadSanitizer
// cannot see (Debian's gRPC is not instrumented), so every access to a
// plugin's state, its construction and destruction included, goes through
// the plugin's mutex: uncontended, and the ordering becomes visible.

// Non-blocking: the token is in memory; a changed file costs one read,
// at most once a second, on the calling thread.
class TokenFilePlugin : public grpc::MetadataCredentialsPlugin {
 public:
  explicit TokenFilePlugin(std::string path) : file_(std::move(path)) {
    absl::MutexLock lock(&mutex_);
    Refresh();
  }
  ~TokenFilePlugin() override { absl::MutexLock lock(&mutex_); }

  bool has_token() const {
    absl::MutexLock lock(&mutex_);
    return !header_.empty();
  }

  bool IsBlocking() const override { return false; }
  const char* GetType() const override { return "taaco-token-file"; }

  grpc::Status GetMetadata(
      grpc::string_ref /*service_url*/, grpc::string_ref /*method_name*/,
      const grpc::AuthContext& /*channel_auth_context*/,
      std::multimap<std::string, std::string>* metadata) override {
    absl::MutexLock lock(&mutex_);
    Refresh();
    metadata->insert({"authorization", header_});
    return grpc::Status::OK;
  }

 private:
  // An emptied file keeps the previous token: an operator writing a new
  // one in place must not make calls fail in between.
  void Refresh() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_) {
    std::optional<std::string> contents = file_.ReadIfChanged();
    if (!contents.has_value()) return;
    const absl::string_view token = absl::StripAsciiWhitespace(*contents);
    if (token.empty()) return;
    const bool first = header_.empty();
    header_ = absl::StrCat("Bearer ", token);
    if (!first)
      Log(LogLevel::kInfo, "token_reloaded", {{"file", file_.path()}});
  }

  mutable absl::Mutex mutex_;
  WatchedFile file_ ABSL_GUARDED_BY(mutex_);
  std::string header_ ABSL_GUARDED_BY(mutex_);
};

class FixedTokenPlugin : public grpc::MetadataCredentialsPlugin {
 public:
  explicit FixedTokenPlugin(const std::string& token) {
    absl::MutexLock lock(&mutex_);
    header_ = absl::StrCat("Bearer ", token);
  }
  ~FixedTokenPlugin() override { absl::MutexLock lock(&mutex_); }
  bool IsBlocking() const override { return false; }
  const char* GetType() const override { return "taaco-token"; }
  grpc::Status GetMetadata(
      grpc::string_ref, grpc::string_ref, const grpc::AuthContext&,
      std::multimap<std::string, std::string>* metadata) override {
    absl::MutexLock lock(&mutex_);
    metadata->insert({"authorization", header_});
    return grpc::Status::OK;
  }

 private:
  absl::Mutex mutex_;
  std::string header_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace

absl::StatusOr<std::shared_ptr<grpc::CallCredentials>>
BearerTokenFileCredentials(const std::string& token_file) {
  auto plugin = std::make_unique<TokenFilePlugin>(token_file);
  if (!plugin->has_token()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "token file ", token_file, ": cannot be read or holds no token"));
  }
  return grpc::MetadataCredentialsFromPlugin(std::move(plugin));
}

std::shared_ptr<grpc::CallCredentials> BearerTokenCredentials(
    const std::string& token) {
  return grpc::MetadataCredentialsFromPlugin(std::make_unique<FixedTokenPlugin>(
      std::string(absl::StripAsciiWhitespace(token))));
}

}  // namespace taaco
