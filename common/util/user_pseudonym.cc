#include "common/util/user_pseudonym.h"

#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/rand.h>

#include "absl/base/thread_annotations.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"

namespace taaco {
namespace {

struct PseudonymConfig {
  absl::Mutex mutex;
  bool configured ABSL_GUARDED_BY(mutex) = false;
  bool plain ABSL_GUARDED_BY(mutex) = false;
  std::string key ABSL_GUARDED_BY(mutex);
};

PseudonymConfig& Config() {
  static auto* config = new PseudonymConfig;
  return *config;
}

std::string RandomKey() {
  std::string key(32, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(key.data()),
                 static_cast<int>(key.size())) != 1) {
    // Without randomness nothing here can be kept secret: name nobody.
    key.clear();
  }
  return key;
}

}  // namespace

absl::Status ConfigureLoggedUserIds(bool plain, std::string key) {
  if (!key.empty() && key.size() < kMinPseudonymKeyBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("log pseudonym key: at least ", kMinPseudonymKeyBytes,
                     " bytes, got ", key.size()));
  }
  if (key.empty()) key = RandomKey();
  PseudonymConfig& config = Config();
  absl::MutexLock lock(&config.mutex);
  config.plain = plain;
  config.key = std::move(key);
  config.configured = true;
  return absl::OkStatus();
}

std::string LoggedUserId(absl::string_view user_id) {
  PseudonymConfig& config = Config();
  std::string key;
  {
    absl::MutexLock lock(&config.mutex);
    if (!config.configured) {
      config.key = RandomKey();
      config.configured = true;
    }
    if (config.plain) return std::string(user_id);
    key = config.key;
  }
  return KeyedPseudonym(key, user_id);
}

std::string KeyedPseudonym(absl::string_view key, absl::string_view user_id) {
  if (key.empty()) return "u_?";
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  if (HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()),
           reinterpret_cast<const unsigned char*>(user_id.data()),
           user_id.size(), digest, &length) == nullptr ||
      length < 8) {
    return "u_?";
  }
  return absl::StrCat("u_", absl::BytesToHexString(absl::string_view(
                                reinterpret_cast<const char*>(digest), 8)));
}

}  // namespace taaco
