// StateVariableIndex answers exactly what Vocabulary::StateIndex answers.
#include "common/core/domain/state_variable_index.h"

#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(StateVariableIndexTest, AgreesWithTheVocabularyScan) {
  Vocabulary vocabulary;
  // The third collides with the first once normalized: both find index 0.
  vocabulary.state_variables = {"User is asleep", "adverse weather",
                                "user  is ASLEEP ", "weekend"};
  const StateVariableIndex index(vocabulary);
  for (const char* name :
       {"User is asleep", "user is asleep", "  USER IS\tASLEEP",
        "user  is ASLEEP ", "adverse weather", "Adverse Weather", "weekend",
        "week end", "", "user is awake"}) {
    SCOPED_TRACE(name);
    EXPECT_EQ(index.Find(name), vocabulary.StateIndex(name));
  }
  EXPECT_EQ(index.Find("user  is ASLEEP "), 0);
  EXPECT_EQ(index.Find("WEEKEND"), 3);
  EXPECT_EQ(index.Find("user is awake"), -1);
  EXPECT_EQ(StateVariableIndex().Find("weekend"), -1);
}

}  // namespace
}  // namespace taaco
