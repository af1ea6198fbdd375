#include "common/auth/token_issuer.h"

#include <jwt.h>
#include <openssl/ec.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>

#include <cstdlib>
#include <memory>

#include "absl/strings/escaping.h"
#include "absl/time/clock.h"
#include "nlohmann/json.hpp"

namespace taaco::auth {
namespace {

std::string BioContents(BIO* bio) {
  char* data = nullptr;
  const long size = BIO_get_mem_data(bio, &data);
  return std::string(data, static_cast<size_t>(size));
}

}  // namespace

absl::StatusOr<KeyPair> GenerateKeyPair() {
  std::unique_ptr<EVP_PKEY_CTX, decltype(&EVP_PKEY_CTX_free)> context(
      EVP_PKEY_CTX_new_id(EVP_PKEY_EC, nullptr), EVP_PKEY_CTX_free);
  EVP_PKEY* raw = nullptr;
  if (context == nullptr || EVP_PKEY_keygen_init(context.get()) <= 0 ||
      EVP_PKEY_CTX_set_ec_paramgen_curve_nid(context.get(),
                                             NID_X9_62_prime256v1) <= 0 ||
      EVP_PKEY_keygen(context.get(), &raw) <= 0) {
    return absl::InternalError("cannot generate a P-256 key");
  }
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(raw, EVP_PKEY_free);
  std::unique_ptr<BIO, decltype(&BIO_free)> private_bio(BIO_new(BIO_s_mem()),
                                                        BIO_free);
  std::unique_ptr<BIO, decltype(&BIO_free)> public_bio(BIO_new(BIO_s_mem()),
                                                       BIO_free);
  if (!PEM_write_bio_PrivateKey(private_bio.get(), key.get(), nullptr, nullptr,
                                0, nullptr, nullptr) ||
      !PEM_write_bio_PUBKEY(public_bio.get(), key.get())) {
    return absl::InternalError("cannot write the key pair as PEM");
  }
  return KeyPair{BioContents(private_bio.get()), BioContents(public_bio.get())};
}

absl::StatusOr<std::string> IssueToken(const std::string& private_pem,
                                       const Principal& principal,
                                       absl::Duration lifetime) {
  jwt_t* raw = nullptr;
  if (jwt_new(&raw) != 0) return absl::InternalError("jwt_new failed");
  std::unique_ptr<jwt_t, decltype(&jwt_free)> jwt(raw, jwt_free);
  std::string token_id = principal.token_id;
  if (token_id.empty()) {
    unsigned char random[16];
    if (RAND_bytes(random, sizeof(random)) != 1) {
      return absl::InternalError("no randomness for a token id");
    }
    token_id = absl::BytesToHexString(absl::string_view(
        reinterpret_cast<const char*>(random), sizeof(random)));
  }
  const int64_t now = absl::ToUnixSeconds(absl::Now());
  nlohmann::json claims = {
      {"sub", principal.subject},
      {"role", std::string(RoleName(principal.role))},
      {"jti", token_id},
      {"iat", now},
      {"exp", now + absl::ToInt64Seconds(lifetime)},
  };
  if (principal.role == Role::kRobot || principal.role == Role::kCaregiver) {
    claims["users"] = principal.users;
  }
  if (jwt_add_grants_json(jwt.get(), claims.dump().c_str()) != 0) {
    return absl::InvalidArgumentError("the claims cannot be encoded");
  }
  if (jwt_set_alg(jwt.get(), JWT_ALG_ES256,
                  reinterpret_cast<const unsigned char*>(private_pem.data()),
                  static_cast<int>(private_pem.size())) != 0) {
    return absl::InvalidArgumentError("not an ES256 (P-256) private key");
  }
  char* encoded = jwt_encode_str(jwt.get());
  if (encoded == nullptr) {
    return absl::InvalidArgumentError(
        "the token cannot be signed with this key (not a P-256 private key?)");
  }
  std::string token(encoded);
  std::free(encoded);  // libjwt hands out malloc'd strings
  return token;
}

}  // namespace taaco::auth
