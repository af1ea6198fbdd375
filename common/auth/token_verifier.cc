#include "common/auth/token_verifier.h"

#include <jwt.h>
#include <openssl/evp.h>
#include <openssl/pem.h>

#include <cstdlib>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"

namespace taaco::auth {
namespace {

absl::Status Unauthenticated(absl::string_view why) {
  return absl::UnauthenticatedError(absl::StrCat("bearer token: ", why));
}

// Whether a JSON document names a key twice in one object. libjwt hands
// over the claims as its own parser kept them, the last of repeated keys
// winning, so a token saying "role" twice must be caught in its own text.
class RepeatedKeyFinder : public nlohmann::json_sax<nlohmann::json> {
 public:
  bool repeated() const { return repeated_; }

  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override {
    keys_.emplace_back();
    return true;
  }
  bool key(string_t& name) override {
    if (keys_.empty() || keys_.back().insert(name).second) return true;
    repeated_ = true;
    return false;  // stops the parse
  }
  bool end_object() override {
    if (!keys_.empty()) keys_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&,
                   const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  std::vector<std::set<std::string>> keys_;
  bool repeated_ = false;
};

// OK unless the token's header or claims repeat a key.
absl::Status RejectRepeatedKeys(absl::string_view token) {
  const std::vector<absl::string_view> parts = absl::StrSplit(token, '.');
  if (parts.size() != 3) return Unauthenticated("malformed");
  for (int part = 0; part < 2; ++part) {
    std::string json;
    if (!absl::WebSafeBase64Unescape(parts[part], &json)) {
      return Unauthenticated("malformed");
    }
    RepeatedKeyFinder finder;
    nlohmann::json::sax_parse(json, &finder);
    if (finder.repeated()) {
      return Unauthenticated(part == 0 ? "its header repeats a key"
                                       : "its claims repeat a key");
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<TokenVerifier>> TokenVerifier::Create(
    std::string public_key_pem, std::string revocation_file,
    const MonotonicClock& clock) {
  // Parsed once here, so that a wrong file fails at start-up, not per call.
  std::unique_ptr<BIO, decltype(&BIO_free)> bio(
      BIO_new_mem_buf(public_key_pem.data(),
                      static_cast<int>(public_key_pem.size())),
      BIO_free);
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_bio_PUBKEY(bio.get(), nullptr, nullptr, nullptr), EVP_PKEY_free);
  if (key == nullptr || EVP_PKEY_base_id(key.get()) != EVP_PKEY_EC) {
    return absl::InvalidArgumentError(
        "auth public key: not a PEM EC (P-256) public key");
  }
  return std::unique_ptr<TokenVerifier>(new TokenVerifier(
      std::move(public_key_pem), std::move(revocation_file), clock));
}

absl::StatusOr<Principal> TokenVerifier::Decode(
    const std::string& token) const {
  jwt_t* raw = nullptr;
  if (jwt_decode(&raw, token.c_str(),
                 reinterpret_cast<const unsigned char*>(public_key_pem_.data()),
                 static_cast<int>(public_key_pem_.size())) != 0 ||
      raw == nullptr) {
    return Unauthenticated("not a token signed by this deployment's key");
  }
  std::unique_ptr<jwt_t, decltype(&jwt_free)> jwt(raw, jwt_free);
  // jwt_decode checks the signature with the algorithm the header names:
  // only ES256 is ours.
  if (jwt_get_alg(jwt.get()) != JWT_ALG_ES256) {
    return Unauthenticated("signed with an algorithm other than ES256");
  }
  RETURN_IF_ERROR(RejectRepeatedKeys(token));
  char* grants = jwt_get_grants_json(jwt.get(), nullptr);
  if (grants == nullptr) return Unauthenticated("no claims");
  const nlohmann::json claims =
      nlohmann::json::parse(grants, nullptr, /*allow_exceptions=*/false);
  std::free(grants);
  if (!claims.is_object()) return Unauthenticated("malformed claims");
  Principal principal;
  const auto string_claim = [&](const char* name, std::string& out) {
    const auto it = claims.find(name);
    if (it == claims.end() || !it->is_string()) return false;
    out = it->get<std::string>();
    return !out.empty();
  };
  std::string role;
  if (!string_claim("sub", principal.subject) || !string_claim("role", role)) {
    return Unauthenticated("no subject or role");
  }
  absl::StatusOr<Role> parsed_role = ParseRole(role);
  if (!parsed_role.ok()) return Unauthenticated("unknown role");
  principal.role = *parsed_role;
  // Every token can be revoked: one without an id is not accepted.
  if (!string_claim("jti", principal.token_id)) {
    return Unauthenticated("no token id (jti)");
  }
  const auto exp = claims.find("exp");
  if (exp == claims.end() || !exp->is_number_integer()) {
    return Unauthenticated("no expiry");
  }
  principal.expires_unix = exp->get<int64_t>();
  const auto iat = claims.find("iat");
  if (iat == claims.end() || !iat->is_number_integer()) {
    return Unauthenticated("no issue time (iat)");
  }
  principal.issued_at_unix = iat->get<int64_t>();
  if (principal.expires_unix - principal.issued_at_unix >
      absl::ToInt64Seconds(kMaxLifetime)) {
    return Unauthenticated("lives longer than the maximum of 366 days");
  }
  if (const auto nbf = claims.find("nbf"); nbf != claims.end()) {
    if (!nbf->is_number_integer()) return Unauthenticated("malformed nbf");
    principal.not_before_unix = nbf->get<int64_t>();
  }
  if (principal.role == Role::kRobot || principal.role == Role::kCaregiver) {
    const auto users = claims.find("users");
    if (users == claims.end() || !users->is_array()) {
      return Unauthenticated("a robot or caregiver token must name its users");
    }
    for (const nlohmann::json& user : *users) {
      if (!user.is_string()) return Unauthenticated("malformed users");
      principal.users.push_back(user.get<std::string>());
    }
  }
  return principal;
}

absl::StatusOr<Principal> TokenVerifier::Verify(absl::string_view token) {
  if (token.empty()) return Unauthenticated("empty");
  if (token.size() > kMaxTokenBytes) return Unauthenticated("too long");
  const std::string key(token);
  const int64_t now = absl::ToUnixSeconds(absl::Now());
  std::optional<Principal> principal;
  {
    absl::MutexLock lock(&mutex_);
    if (const Principal* cached = verified_.Find(key)) principal = *cached;
  }
  if (!principal.has_value()) {
    absl::StatusOr<Principal> decoded = Decode(key);
    if (!decoded.ok()) return decoded.status();
    principal = *std::move(decoded);
    if (principal->expires_unix > now) {
      absl::MutexLock lock(&mutex_);
      verified_.Put(key, *principal);
    }
  }
  if (principal->expires_unix <= now) {
    absl::MutexLock lock(&mutex_);
    verified_.Erase(key);
    return Unauthenticated("expired");
  }
  if (principal->not_before_unix > now) return Unauthenticated("not yet valid");
  // A token from the future, or one that would outlive the maximum from
  // now on, was not issued as taaco-admin issues them.
  const int64_t skew = absl::ToInt64Seconds(kClockSkew);
  if (principal->issued_at_unix > now + skew) {
    return Unauthenticated("issued in the future");
  }
  if (principal->expires_unix - now >
      absl::ToInt64Seconds(kMaxLifetime) + skew) {
    return Unauthenticated("expires later than the maximum of 366 days allows");
  }
  if (revocations_.IsRevoked(principal->token_id)) {
    return Unauthenticated("revoked");
  }
  return *std::move(principal);
}

}  // namespace taaco::auth
