// ConceptIds: one stable id per normalized concept text, shared by threads.
#include "services/personalization/concept_ids.h"

#include <set>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

TEST(ConceptIdsTest, InternAssignsOneStableIdPerText) {
  ConceptIds ids;
  const uint32_t sharp = ids.Intern("is sharp");
  const uint32_t heavy = ids.Intern("is heavy");
  EXPECT_NE(sharp, heavy);
  EXPECT_EQ(ids.Intern("is sharp"), sharp);
  EXPECT_EQ(ids.Find("is heavy"), heavy);
}

TEST(ConceptIdsTest, FindAssignsNothing) {
  ConceptIds ids;
  EXPECT_FALSE(ids.Find("is fragile").has_value());
  EXPECT_FALSE(ids.Find("is fragile").has_value());
  const uint32_t fragile = ids.Intern("is fragile");
  EXPECT_EQ(ids.Find("is fragile"), fragile);
}

TEST(ConceptIdsTest, ThreadsInterningTheSameTextsAgree) {
  ConceptIds ids;
  constexpr int kThreads = 4, kTexts = 500;
  std::vector<std::vector<uint32_t>> seen(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kTexts; ++i) {
        // Each thread in another order, so that first sights race.
        const int text = (i * (t + 1) * 7) % kTexts;
        seen[t].push_back(ids.Intern(absl::StrCat("concept ", text)));
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  std::set<uint32_t> distinct;
  for (int i = 0; i < kTexts; ++i) {
    const uint32_t id = *ids.Find(absl::StrCat("concept ", i));
    EXPECT_TRUE(distinct.insert(id).second) << "text " << i;
    EXPECT_LT(id, static_cast<uint32_t>(kTexts));
  }
  for (int t = 0; t < kThreads; ++t) {
    for (int i = 0; i < kTexts; ++i) {
      const int text = (i * (t + 1) * 7) % kTexts;
      EXPECT_EQ(seen[t][i], *ids.Find(absl::StrCat("concept ", text)));
    }
  }
}

// Users adding ever new concepts cannot grow the interner: past its
// capacity new texts get kNone (their scores are then fetched, not kept),
// and the ids already given stay as they are.
TEST(ConceptIdsTest, GivesAtMostItsCapacityOfIds) {
  ConceptIds ids(/*capacity=*/3);
  const uint32_t a = ids.Intern("a"), b = ids.Intern("b"), c = ids.Intern("c");
  EXPECT_EQ(ids.Intern("d"), ConceptIds::kNone);
  EXPECT_FALSE(ids.Find("d").has_value());
  EXPECT_EQ(ids.Intern("a"), a);
  EXPECT_EQ(ids.Intern("b"), b);
  EXPECT_EQ(ids.Intern("c"), c);
  EXPECT_EQ(std::set<uint32_t>({a, b, c}).size(), 3u);
}

}  // namespace
}  // namespace taaco
