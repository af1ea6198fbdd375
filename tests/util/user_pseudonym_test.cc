// Users in logs: a keyed pseudonym that stays the same for one key, differs
// between keys, and cannot be told from the id without the key; the plain
// mode for debugging; keys too short to be secret are refused.
#include "common/util/user_pseudonym.h"

#include "absl/strings/match.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(UserPseudonymTest, AKeyedPseudonymByDefaultTheIdOnlyWhenAskedFor) {
  const std::string key = "a key of at least sixteen bytes";
  ASSERT_TRUE(ConfigureLoggedUserIds(false, key).ok());
  const std::string alice = LoggedUserId("alice");
  EXPECT_TRUE(absl::StartsWith(alice, "u_")) << alice;
  EXPECT_EQ(alice.size(), 2u + 16u);
  EXPECT_FALSE(absl::StrContains(alice, "alice"));
  EXPECT_EQ(LoggedUserId("alice"), alice);  // stable for the key
  EXPECT_NE(LoggedUserId("bob"), alice);

  // Another key (another deployment, or a process without a key file):
  // another pseudonym for the same person.
  ASSERT_TRUE(ConfigureLoggedUserIds(false, "another key, also long").ok());
  EXPECT_NE(LoggedUserId("alice"), alice);
  ASSERT_TRUE(ConfigureLoggedUserIds(false, "").ok());  // a random key
  const std::string random = LoggedUserId("alice");
  EXPECT_TRUE(absl::StartsWith(random, "u_"));
  EXPECT_NE(random, alice);

  // Back to the first key: the first pseudonym.
  ASSERT_TRUE(ConfigureLoggedUserIds(false, key).ok());
  EXPECT_EQ(LoggedUserId("alice"), alice);

  ASSERT_TRUE(ConfigureLoggedUserIds(true, key).ok());
  EXPECT_EQ(LoggedUserId("alice"), "alice");
}

TEST(UserPseudonymTest, AShortKeyIsRefused) {
  const absl::Status refused = ConfigureLoggedUserIds(false, "too short");
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace taaco
