#include "common/core/model/question_ranking.h"

#include <vector>

#include "gtest/gtest.h"

namespace taaco {
namespace {

SituationAnswer Answer(int candidate, int true_variable, double now,
                       double later, double remind, double leave) {
  return {candidate, true_variable, {now, later, remind, leave}};
}

TEST(QuestionRankingTest, ACertainCandidateComesAfterEveryUncertainOne) {
  const std::vector<SituationAnswer> answers = {
      Answer(0, -1, 0.97, 0.01, 0.01, 0.01),  // certain
      Answer(0, 0, 0.95, 0.03, 0.01, 0.01),
      Answer(1, -1, 0.40, 0.35, 0.15, 0.10),  // unsure
      Answer(1, 0, 0.80, 0.10, 0.05, 0.05),
      Answer(2, -1, 0.70, 0.05, 0.20, 0.05),
      Answer(2, 0, 0.50, 0.02, 0.46, 0.02),  // unsure when variable 0 holds
  };
  const std::vector<RankedQuestion> ranked = RankQuestions(answers, 3);
  ASSERT_EQ(ranked.size(), 3u);
  EXPECT_EQ(ranked[0].candidate, 2);
  EXPECT_EQ(ranked[0].true_variable, 0);
  EXPECT_EQ(ranked[0].first, Adaptation::kDoNow);
  EXPECT_EQ(ranked[0].second, Adaptation::kRemind);
  EXPECT_NEAR(ranked[0].uncertainty, 1 - (0.50 - 0.46), 1e-12);
  EXPECT_EQ(ranked[1].candidate, 1);
  EXPECT_EQ(ranked[1].true_variable, -1);
  EXPECT_EQ(ranked[2].candidate, 0);
  EXPECT_GE(ranked[0].uncertainty, ranked[1].uncertainty);
  EXPECT_GE(ranked[1].uncertainty, ranked[2].uncertainty);
}

TEST(QuestionRankingTest, TiesGoToTheEarlierCandidateAndTheUsualSituation) {
  const std::vector<SituationAnswer> answers = {
      Answer(0, -1, 0.5, 0.5, 0, 0), Answer(0, 0, 0.5, 0.5, 0, 0),
      Answer(1, -1, 0.5, 0.5, 0, 0), Answer(1, 1, 0.5, 0.5, 0, 0)};
  for (int repeat = 0; repeat < 3; ++repeat) {
    const std::vector<RankedQuestion> ranked = RankQuestions(answers, 5);
    ASSERT_EQ(ranked.size(), 2u);  // one question per candidate
    EXPECT_EQ(ranked[0].candidate, 0);
    EXPECT_EQ(ranked[0].true_variable, -1);
    EXPECT_EQ(ranked[1].candidate, 1);
    EXPECT_EQ(ranked[1].true_variable, -1);
  }
  EXPECT_EQ(RankQuestions(answers, 1).size(), 1u);
  EXPECT_TRUE(RankQuestions(answers, 0).empty());
}

TEST(QuestionRankingTest, TheReasonNamesBothAdaptationsAndTheSituation) {
  RankedQuestion question;
  question.first = Adaptation::kDoNow;
  question.second = Adaptation::kRemind;
  question.true_variable = 1;
  EXPECT_EQ(QuestionReason(question, {"user is asleep", "guests are present"}),
            "unsure between do now and remind when guests are present");
  question.true_variable = -1;
  question.second = Adaptation::kNoAction;
  EXPECT_EQ(QuestionReason(question, {"user is asleep"}),
            "unsure between do now and leave alone as usual");
}

}  // namespace
}  // namespace taaco
