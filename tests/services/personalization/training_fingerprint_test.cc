// TrainingFingerprint: equal inputs give equal digests on any replica, and
// inputs that differ only in where one text ends do not.
#include "services/personalization/training_fingerprint.h"

#include <initializer_list>
#include <string>

#include "gtest/gtest.h"

namespace taaco {
namespace {

Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is fragile"};
  vocabulary.state_variables = {"user is asleep"};
  return vocabulary;
}

std::string Of(std::initializer_list<const char*> texts,
               const Vocabulary& vocabulary = Vocabulary()) {
  TrainingFingerprint fingerprint;
  for (const char* text : texts) fingerprint.Add(text);
  fingerprint.AddVocabulary(vocabulary);
  return fingerprint.Hex();
}

TEST(TrainingFingerprintTest, EqualInputsGiveEqualDigestsOfSixteenHexDigits) {
  const std::string digest = Of({"fb_1", "fb_2"}, SmallVocabulary());
  EXPECT_EQ(digest, Of({"fb_1", "fb_2"}, SmallVocabulary()));
  ASSERT_EQ(digest.size(), 16u);
  EXPECT_EQ(digest.find_first_not_of("0123456789abcdef"), std::string::npos);
}

TEST(TrainingFingerprintTest, WhereATextEndsAndWhatFollowsCount) {
  EXPECT_NE(Of({"ab", "c"}), Of({"a", "bc"}));
  EXPECT_NE(Of({"fb_1", "fb_2"}), Of({"fb_2", "fb_1"}));
  EXPECT_NE(Of({"fb_1"}), Of({"fb_1", ""}));
  // A concept moved to the state variables is another vocabulary.
  Vocabulary moved;
  moved.state_variables = {"is fragile", "user is asleep"};
  EXPECT_NE(Of({"fb_1"}, SmallVocabulary()), Of({"fb_1"}, moved));
}

}  // namespace
}  // namespace taaco
