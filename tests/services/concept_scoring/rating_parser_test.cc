// ParseRating on what models write when asked for a 1-10 rating.
#include "services/concept_scoring/rating_parser.h"

#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(RatingParserTest, ReadsTheRatingsModelsActuallyWrite) {
  EXPECT_EQ(ParseRating("7"), 7);
  EXPECT_EQ(ParseRating(" 10\n"), 10);
  EXPECT_EQ(ParseRating("7/10"), 7);
  EXPECT_EQ(ParseRating("Rating: 7"), 7);
  EXPECT_EQ(ParseRating("**Rating:** 3"), 3);
  EXPECT_EQ(ParseRating("I would rate it a 6 out of 10 because it is sharp."),
            6);
  EXPECT_EQ(ParseRating("On a scale of 1 to 10, I'd say 8."), 8);
  EXPECT_EQ(ParseRating("Score: 2. It rarely applies."), 2);
}

TEST(RatingParserTest, RefusesWhatIsNotARating) {
  EXPECT_EQ(ParseRating(""), std::nullopt);
  EXPECT_EQ(ParseRating("I cannot answer that."), std::nullopt);
  EXPECT_EQ(ParseRating("42"), std::nullopt);
  EXPECT_EQ(ParseRating("0"), std::nullopt);
  EXPECT_EQ(ParseRating("7.5"), std::nullopt);
  EXPECT_EQ(ParseRating("either 3 or 8"), std::nullopt);
}

}  // namespace
}  // namespace taaco
