// Tokens that must pass and every way one must not: other keys, other
// algorithms (HS256 keyed with the public key, "none"), tampered claims,
// expiry, nbf, lifetimes beyond the maximum, issue times in the future,
// repeated keys, revocation, missing claims.
#include "common/auth/token_verifier.h"

#include <jwt.h>
#include <openssl/bn.h>
#include <openssl/ecdsa.h>
#include <openssl/evp.h>
#include <openssl/pem.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "common/auth/token_inspection.h"
#include "common/auth/token_issuer.h"
#include "gtest/gtest.h"

namespace taaco::auth {
namespace {

class TokenVerifierTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<KeyPair> pair = GenerateKeyPair();
    ASSERT_TRUE(pair.ok()) << pair.status();
    keys_ = *pair;
    absl::StatusOr<std::unique_ptr<TokenVerifier>> verifier =
        TokenVerifier::Create(keys_.public_pem, "");
    ASSERT_TRUE(verifier.ok()) << verifier.status();
    verifier_ = std::move(*verifier);
  }

  std::string Issue(Role role, std::vector<std::string> users,
                    absl::Duration lifetime = absl::Hours(1),
                    const std::string& private_pem = "") {
    Principal principal;
    principal.subject = "robot-7";
    principal.role = role;
    principal.users = std::move(users);
    absl::StatusOr<std::string> token =
        IssueToken(private_pem.empty() ? keys_.private_pem : private_pem,
                   principal, lifetime);
    EXPECT_TRUE(token.ok()) << token.status();
    return token.ok() ? *token : "";
  }

  // A token with these claims signed by libjwt with `alg` and `key`.
  static std::string Forge(const std::string& claims_json, jwt_alg_t alg,
                           const std::string& key) {
    jwt_t* jwt = nullptr;
    EXPECT_EQ(jwt_new(&jwt), 0);
    EXPECT_EQ(jwt_add_grants_json(jwt, claims_json.c_str()), 0);
    EXPECT_EQ(jwt_set_alg(jwt, alg,
                          key.empty() ? nullptr
                                      : reinterpret_cast<const unsigned char*>(
                                            key.data()),
                          static_cast<int>(key.size())),
              0);
    char* encoded = jwt_encode_str(jwt);
    std::string token = encoded != nullptr ? encoded : "";
    std::free(encoded);
    jwt_free(jwt);
    return token;
  }

  static std::string Claims(const std::string& extra = "") {
    const int64_t now = absl::ToUnixSeconds(absl::Now());
    return "{\"sub\":\"x\",\"role\":\"operator\",\"jti\":\"j1\",\"iat\":" +
           std::to_string(now) + ",\"exp\":" + std::to_string(now + 3600) +
           extra + "}";
  }

  // A token signed ES256 by this test's key over exactly these header and
  // claims texts (libjwt would re-serialize them, dropping repeated keys).
  std::string SignVerbatim(const std::string& header,
                           const std::string& claims) const {
    const std::string input = absl::WebSafeBase64Escape(header) + "." +
                              absl::WebSafeBase64Escape(claims);
    BIO* bio = BIO_new_mem_buf(keys_.private_pem.data(),
                               static_cast<int>(keys_.private_pem.size()));
    EVP_PKEY* key = PEM_read_bio_PrivateKey(bio, nullptr, nullptr, nullptr);
    BIO_free(bio);
    EXPECT_NE(key, nullptr);
    EVP_MD_CTX* context = EVP_MD_CTX_new();
    size_t size = 0;
    EXPECT_EQ(EVP_DigestSignInit(context, nullptr, EVP_sha256(), nullptr, key),
              1);
    EXPECT_EQ(
        EVP_DigestSign(context, nullptr, &size,
                       reinterpret_cast<const unsigned char*>(input.data()),
                       input.size()),
        1);
    std::string der(size, '\0');
    EXPECT_EQ(
        EVP_DigestSign(
            context, reinterpret_cast<unsigned char*>(der.data()), &size,
            reinterpret_cast<const unsigned char*>(input.data()), input.size()),
        1);
    EVP_MD_CTX_free(context);
    EVP_PKEY_free(key);
    // JWS wants r and s, 32 bytes each, not DER.
    const unsigned char* cursor =
        reinterpret_cast<const unsigned char*>(der.data());
    ECDSA_SIG* signature =
        d2i_ECDSA_SIG(nullptr, &cursor, static_cast<long>(size));
    EXPECT_NE(signature, nullptr);
    std::string raw(64, '\0');
    BN_bn2binpad(ECDSA_SIG_get0_r(signature),
                 reinterpret_cast<unsigned char*>(raw.data()), 32);
    BN_bn2binpad(ECDSA_SIG_get0_s(signature),
                 reinterpret_cast<unsigned char*>(raw.data()) + 32, 32);
    ECDSA_SIG_free(signature);
    return input + "." + absl::WebSafeBase64Escape(raw);
  }

  KeyPair keys_;
  std::unique_ptr<TokenVerifier> verifier_;
};

TEST_F(TokenVerifierTest, AcceptsItsOwnTokensWithTheirClaims) {
  absl::StatusOr<Principal> principal =
      verifier_->Verify(Issue(Role::kCaregiver, {"u1", "u2"}));
  ASSERT_TRUE(principal.ok()) << principal.status();
  EXPECT_EQ(principal->subject, "robot-7");
  EXPECT_EQ(principal->role, Role::kCaregiver);
  EXPECT_EQ(principal->users, (std::vector<std::string>{"u1", "u2"}));
  EXPECT_FALSE(principal->token_id.empty());
  EXPECT_TRUE(principal->ActsFor("u2"));
  EXPECT_FALSE(principal->ActsFor("u3"));
  // The second look comes from the cache and says the same.
  absl::StatusOr<Principal> again =
      verifier_->Verify(Issue(Role::kCaregiver, {"u1", "u2"}));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->users, principal->users);
}

TEST_F(TokenVerifierTest, RefusesAnotherKeysTokens) {
  absl::StatusOr<KeyPair> other = GenerateKeyPair();
  ASSERT_TRUE(other.ok());
  const absl::StatusOr<Principal> principal = verifier_->Verify(
      Issue(Role::kOperator, {}, absl::Hours(1), other->private_pem));
  EXPECT_EQ(principal.status().code(), absl::StatusCode::kUnauthenticated);
}

TEST_F(TokenVerifierTest, RefusesOtherAlgorithms) {
  // HMAC keyed with the (public) verification key: the classic confusion.
  const std::string hs256 = Forge(Claims(), JWT_ALG_HS256, keys_.public_pem);
  ASSERT_FALSE(hs256.empty());
  EXPECT_EQ(verifier_->Verify(hs256).status().code(),
            absl::StatusCode::kUnauthenticated);
  const std::string none = Forge(Claims(), JWT_ALG_NONE, "");
  ASSERT_FALSE(none.empty());
  EXPECT_EQ(verifier_->Verify(none).status().code(),
            absl::StatusCode::kUnauthenticated);
  // ES256 by the right key passes, so the forgeries fail for their
  // algorithm, not their claims.
  EXPECT_TRUE(
      verifier_->Verify(Forge(Claims(), JWT_ALG_ES256, keys_.private_pem))
          .ok());
}

TEST_F(TokenVerifierTest, RefusesATamperedPayload) {
  const std::string token = Issue(Role::kRobot, {"u1"});
  std::vector<std::string> parts = absl::StrSplit(token, '.');
  ASSERT_EQ(parts.size(), 3u);
  std::string payload;
  ASSERT_TRUE(absl::WebSafeBase64Unescape(parts[1], &payload));
  const size_t at = payload.find("\"robot\"");
  ASSERT_NE(at, std::string::npos);
  payload.replace(at, 7, "\"operator\"");
  parts[1] = absl::WebSafeBase64Escape(payload);
  const std::string tampered = parts[0] + "." + parts[1] + "." + parts[2];
  EXPECT_EQ(verifier_->Verify(tampered).status().code(),
            absl::StatusCode::kUnauthenticated);
}

TEST_F(TokenVerifierTest, RefusesExpiredAndNotYetValidTokens) {
  const absl::StatusOr<Principal> expired =
      verifier_->Verify(Issue(Role::kOperator, {}, absl::Seconds(-5)));
  EXPECT_EQ(expired.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(expired.status().message().find("expired"), std::string::npos);
  const int64_t later = absl::ToUnixSeconds(absl::Now()) + 600;
  const absl::StatusOr<Principal> early =
      verifier_->Verify(Forge(Claims(",\"nbf\":" + std::to_string(later)),
                              JWT_ALG_ES256, keys_.private_pem));
  EXPECT_EQ(early.status().code(), absl::StatusCode::kUnauthenticated);
}

TEST_F(TokenVerifierTest, RefusesTokensMissingClaims) {
  const int64_t exp = absl::ToUnixSeconds(absl::Now()) + 600;
  const std::string e = std::to_string(exp);
  // Every case has an issue time but the one that tests its absence.
  const std::string i = "{\"iat\":" + std::to_string(exp - 600) + ",";
  for (const std::string& claims : std::vector<std::string>{
           i + "\"role\":\"operator\",\"jti\":\"a\",\"exp\":" + e + "}",
           i + "\"sub\":\"x\",\"jti\":\"a\",\"exp\":" + e + "}",
           i + "\"sub\":\"x\",\"role\":\"admin\",\"jti\":\"a\",\"exp\":" + e +
               "}",
           i + "\"sub\":\"x\",\"role\":\"operator\",\"exp\":" + e + "}",
           i + "\"sub\":\"x\",\"role\":\"operator\",\"jti\":\"a\"}",
           "{\"sub\":\"x\",\"role\":\"operator\",\"jti\":\"a\",\"exp\":" +
               e + "}",
           i + "\"sub\":\"x\",\"role\":\"robot\",\"jti\":\"a\",\"exp\":" + e +
               "}",
           i +
               "\"sub\":\"x\",\"role\":\"robot\",\"users\":[1],\"jti\":\"a\","
               "\"exp\":" +
               e + "}",
       }) {
    EXPECT_EQ(verifier_->Verify(Forge(claims, JWT_ALG_ES256, keys_.private_pem))
                  .status()
                  .code(),
              absl::StatusCode::kUnauthenticated)
        << claims;
  }
  EXPECT_EQ(verifier_->Verify("").status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(verifier_->Verify("a.b.c").status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(verifier_->Verify(std::string(8192, 'a')).status().code(),
            absl::StatusCode::kUnauthenticated);
}

TEST_F(TokenVerifierTest, RefusesRepeatedKeys) {
  const std::string header = "{\"alg\":\"ES256\",\"typ\":\"JWT\"}";
  const std::string robot = Claims();
  // The same claims, signed verbatim, pass: the signer is sound.
  EXPECT_TRUE(verifier_->Verify(SignVerbatim(header, robot)).ok());
  // A robot's claims with a second role: libjwt would read the last one.
  const std::string two_roles =
      robot.substr(0, robot.size() - 1) + ",\"role\":\"robot\"}";
  absl::StatusOr<Principal> repeated =
      verifier_->Verify(SignVerbatim(header, two_roles));
  EXPECT_EQ(repeated.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(repeated.status().message().find("repeat"), std::string::npos)
      << repeated.status();
  EXPECT_EQ(
      verifier_
          ->Verify(SignVerbatim("{\"alg\":\"ES256\",\"alg\":\"ES256\"}", robot))
          .status()
          .code(),
      absl::StatusCode::kUnauthenticated);
  // Repeats inside a nested object count too; the same key in two
  // objects does not.
  EXPECT_EQ(
      verifier_
          ->Verify(SignVerbatim(header, robot.substr(0, robot.size() - 1) +
                                            ",\"x\":{\"a\":1,\"a\":2}}"))
          .status()
          .code(),
      absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(
      verifier_
          ->Verify(SignVerbatim(
              header, robot.substr(0, robot.size() - 1) +
                          ",\"x\":{\"sub\":1},\"y\":[{\"a\":1},{\"a\":2}]}"))
          .ok());
}

TEST_F(TokenVerifierTest, RefusesLifetimesBeyondTheMaximumAndTheFuture) {
  const int64_t now = absl::ToUnixSeconds(absl::Now());
  auto claims = [](int64_t iat, int64_t exp) {
    return "{\"sub\":\"x\",\"role\":\"operator\",\"jti\":\"j\",\"iat\":" +
           std::to_string(iat) + ",\"exp\":" + std::to_string(exp) + "}";
  };
  auto verify = [&](int64_t iat, int64_t exp) {
    return verifier_->Verify(
        Forge(claims(iat, exp), JWT_ALG_ES256, keys_.private_pem));
  };
  const int64_t day = 24 * 3600;
  EXPECT_TRUE(verify(now, now + 366 * day).ok());
  EXPECT_TRUE(verify(now + 30, now + 3600).ok());  // within the clock skew
  const absl::StatusOr<Principal> long_lived = verify(now, now + 367 * day);
  EXPECT_EQ(long_lived.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(long_lived.status().message().find("366 days"), std::string::npos)
      << long_lived.status();
  // Backdating the issue time does not buy a longer life.
  EXPECT_EQ(verify(now - 300 * day, now + 100 * day).status().code(),
            absl::StatusCode::kUnauthenticated);
  const absl::StatusOr<Principal> future = verify(now + 600, now + 3600);
  EXPECT_EQ(future.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(future.status().message().find("future"), std::string::npos)
      << future.status();
  // An issue time far in the future with a matching expiry: refused for
  // expiring beyond the maximum from now, and for its issue time.
  EXPECT_EQ(verify(now + 200 * day, now + 500 * day).status().code(),
            absl::StatusCode::kUnauthenticated);
  // taaco-admin's own tokens at the maximum lifetime pass.
  EXPECT_TRUE(
      verifier_->Verify(Issue(Role::kOperator, {}, TokenVerifier::kMaxLifetime))
          .ok());
}

TEST_F(TokenVerifierTest, RevocationTakesEffectWhenTheFileChanges) {
  const std::string file = ::testing::TempDir() + "/revoked.txt";
  std::filesystem::remove(file);
  FakeMonotonicClock clock;
  absl::StatusOr<std::unique_ptr<TokenVerifier>> verifier =
      TokenVerifier::Create(keys_.public_pem, file, clock);
  ASSERT_TRUE(verifier.ok());
  const std::string token = Issue(Role::kService, {});
  ASSERT_TRUE((*verifier)->Verify(token).ok());  // no file yet: nothing revoked
  absl::StatusOr<std::string> id = UnverifiedTokenId(token);
  ASSERT_TRUE(id.ok());
  std::ofstream(file) << "# revoked ids\n" << *id << "  # lost robot\n";
  // Looked at again only after a second, then refused (even though the
  // verified token is cached).
  EXPECT_TRUE((*verifier)->Verify(token).ok());
  clock.Advance(std::chrono::milliseconds(1100));
  const absl::StatusOr<Principal> revoked = (*verifier)->Verify(token);
  EXPECT_EQ(revoked.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(revoked.status().message().find("revoked"), std::string::npos);
  // Another token of the same key still passes.
  EXPECT_TRUE((*verifier)->Verify(Issue(Role::kService, {})).ok());
}

TEST_F(TokenVerifierTest, CreateRefusesWhatIsNotAnEcPublicKey) {
  EXPECT_FALSE(TokenVerifier::Create("not a key", "").ok());
  EXPECT_FALSE(TokenVerifier::Create(keys_.private_pem, "").ok());
}

TEST(UnverifiedTokenIdTest, ReadsTheIdOrSaysWhy) {
  absl::StatusOr<KeyPair> pair = GenerateKeyPair();
  ASSERT_TRUE(pair.ok());
  Principal principal;
  principal.subject = "s";
  principal.role = Role::kOperator;
  principal.token_id = "fixed-id";
  absl::StatusOr<std::string> token =
      IssueToken(pair->private_pem, principal, absl::Hours(1));
  ASSERT_TRUE(token.ok());
  EXPECT_EQ(*UnverifiedTokenId(*token), "fixed-id");
  EXPECT_FALSE(UnverifiedTokenId("abc").ok());
  EXPECT_FALSE(UnverifiedTokenId("a.b.c").ok());
}

}  // namespace
}  // namespace taaco::auth
