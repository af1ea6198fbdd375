// taaco-admin: the deployment's signing key, its tokens, their revocation.
//   taaco-admin keygen --out=DIR
//   taaco-admin token --key=DIR/private.pem --role=caregiver --sub=NAME
//                     --users=u1,u2 [--ttl=24h]
//   taaco-admin revoke --revoked=FILE (--token=TOKEN | --id=JTI)
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/api/request_validation.h"
#include "common/auth/principal.h"
#include "common/auth/token_inspection.h"
#include "common/auth/token_issuer.h"
#include "common/auth/token_verifier.h"
#include "common/util/file_contents.h"

ABSL_FLAG(std::string, out, "", "keygen: folder for private.pem, public.pem");
ABSL_FLAG(std::string, key, "", "token: the private key (PEM) to sign with");
ABSL_FLAG(std::string, role, "",
          "token: robot, caregiver, service or operator");
ABSL_FLAG(std::string, sub, "",
          "token: who holds it (a robot's or app's name)");
ABSL_FLAG(std::vector<std::string>, users, {},
          "token: the user ids a robot or caregiver acts for");
ABSL_FLAG(absl::Duration, ttl, absl::Hours(24),
          "token: how long it is valid (at most 366 days)");
ABSL_FLAG(std::string, revoked, "",
          "revoke: the services' --auth_revoked file");
ABSL_FLAG(std::string, token, "", "revoke: the token to revoke");
ABSL_FLAG(std::string, id, "", "revoke: or just its id (jti)");

namespace taaco {
namespace {

int Fail(absl::string_view message) {
  std::fprintf(stderr, "taaco-admin: %s\n", std::string(message).c_str());
  return 1;
}

// Creates `path` with `mode`, never replacing a file that exists: a key
// pair overwritten by mistake would lock every client out.
absl::Status WriteNewFile(const std::string& path, const std::string& text,
                          mode_t mode) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, mode);
  if (fd < 0) {
    return absl::AlreadyExistsError(
        absl::StrCat(path, ": exists or cannot be created (never replaced)"));
  }
  const bool written = ::write(fd, text.data(), text.size()) ==
                       static_cast<ssize_t>(text.size());
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!written || !synced) {
    return absl::DataLossError(absl::StrCat(path, ": write failed"));
  }
  return absl::OkStatus();
}

int KeyGen() {
  const std::string dir = absl::GetFlag(FLAGS_out);
  if (dir.empty()) return Fail("keygen needs --out=DIR");
  ::mkdir(dir.c_str(), 0700);
  absl::StatusOr<auth::KeyPair> pair = auth::GenerateKeyPair();
  if (!pair.ok()) return Fail(pair.status().message());
  const std::string private_path = dir + "/private.pem";
  const std::string public_path = dir + "/public.pem";
  struct stat existing;
  if (::stat(private_path.c_str(), &existing) == 0 ||
      ::stat(public_path.c_str(), &existing) == 0) {
    return Fail(
        absl::StrCat(dir, " already holds a key pair (never replaced)"));
  }
  if (absl::Status s = WriteNewFile(private_path, pair->private_pem, 0600);
      !s.ok()) {
    return Fail(s.message());
  }
  if (absl::Status s = WriteNewFile(public_path, pair->public_pem, 0644);
      !s.ok()) {
    return Fail(s.message());
  }
  std::printf(
      "%s (keep secret: it signs tokens)\n%s (give to the services: "
      "--auth_public_key)\n",
      private_path.c_str(), public_path.c_str());
  return 0;
}

int Token() {
  absl::StatusOr<auth::Role> role = auth::ParseRole(absl::GetFlag(FLAGS_role));
  if (!role.ok())
    return Fail(absl::StrCat("--role: ", role.status().message()));
  auth::Principal principal;
  principal.role = *role;
  principal.subject = absl::GetFlag(FLAGS_sub);
  if (absl::Status s = ValidateId(principal.subject, "--sub"); !s.ok()) {
    return Fail(s.message());
  }
  principal.users = absl::GetFlag(FLAGS_users);
  const bool per_user = principal.role == auth::Role::kRobot ||
                        principal.role == auth::Role::kCaregiver;
  if (per_user && principal.users.empty()) {
    return Fail("a robot or caregiver token needs --users=u1[,u2...]");
  }
  if (!per_user && !principal.users.empty()) {
    return Fail(
        "--users is for robot and caregiver tokens only "
        "(services and operators act for every user)");
  }
  for (const std::string& user : principal.users) {
    if (absl::Status s = ValidateId(user, "--users"); !s.ok()) {
      return Fail(s.message());
    }
  }
  const absl::Duration ttl = absl::GetFlag(FLAGS_ttl);
  if (ttl <= absl::ZeroDuration() || ttl > auth::TokenVerifier::kMaxLifetime) {
    return Fail("--ttl: between 1s and 366 days");
  }
  absl::StatusOr<std::string> key = ReadFileToString(absl::GetFlag(FLAGS_key));
  if (!key.ok()) return Fail(absl::StrCat("--key: ", key.status().message()));
  absl::StatusOr<std::string> token = auth::IssueToken(*key, principal, ttl);
  if (!token.ok()) return Fail(token.status().message());
  std::printf("%s\n", token->c_str());
  return 0;
}

int Revoke() {
  const std::string file = absl::GetFlag(FLAGS_revoked);
  if (file.empty()) return Fail("revoke needs --revoked=FILE");
  std::string id = absl::GetFlag(FLAGS_id);
  if (id.empty()) {
    absl::StatusOr<std::string> from_token =
        auth::UnverifiedTokenId(absl::GetFlag(FLAGS_token));
    if (!from_token.ok()) {
      return Fail(absl::StrCat("--token: ", from_token.status().message()));
    }
    id = *from_token;
  }
  if (id.find_first_of("#\n\r \t") != std::string::npos) {
    return Fail("--id: no whitespace or '#'");
  }
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) return Fail(absl::StrCat(file, ": cannot be opened"));
  const std::string line = absl::StrCat(
      id, "  # revoked ",
      absl::FormatTime(absl::RFC3339_sec, absl::Now(), absl::UTCTimeZone()),
      "\n");
  const bool ok = ::write(fd, line.data(), line.size()) ==
                      static_cast<ssize_t>(line.size()) &&
                  ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) return Fail(absl::StrCat(file, ": write failed"));
  std::printf("revoked %s (services reading %s refuse it within a second)\n",
              id.c_str(), file.c_str());
  return 0;
}

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(
      "taaco-admin keygen --out=DIR | token --key=PEM --role=R --sub=NAME "
      "[--users=u1,u2] [--ttl=24h] | revoke --revoked=FILE (--token=T | "
      "--id=JTI)");
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  if (args.size() != 2) {
    return taaco::Fail("one command: keygen, token or revoke (--help)");
  }
  const std::string command = args[1];
  if (command == "keygen") return taaco::KeyGen();
  if (command == "token") return taaco::Token();
  if (command == "revoke") return taaco::Revoke();
  return taaco::Fail("unknown command: use keygen, token or revoke");
}
