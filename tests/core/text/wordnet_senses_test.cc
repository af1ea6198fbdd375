// WordNet's view of short texts: base forms, compounds, shared hypernyms,
// and the same answers from many threads at once.
#include "common/core/text/wordnet_senses.h"

#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

std::vector<std::string> Synsets(const std::string& text) {
  std::vector<std::string> out;
  for (const WordSense& sense : WordSenses(text)) out.push_back(sense.synset);
  return out;
}

// The noun synsets only ("n:..."): "knife" is also a verb, "knives" is not.
std::vector<std::string> NounSynsets(const std::string& text) {
  std::vector<std::string> out;
  for (const std::string& synset : Synsets(text)) {
    if (synset.rfind("n:", 0) == 0) out.push_back(synset);
  }
  return out;
}

// Cosine of the two texts' weighted synsets.
double Relatedness(const std::string& a, const std::string& b) {
  absl::flat_hash_map<std::string, double> weights;
  double norm_a = 0, norm_b = 0, dot = 0;
  for (const WordSense& sense : WordSenses(a)) {
    weights[sense.synset] = sense.weight;
    norm_a += sense.weight * sense.weight;
  }
  for (const WordSense& sense : WordSenses(b)) {
    norm_b += sense.weight * sense.weight;
    if (auto it = weights.find(sense.synset); it != weights.end()) {
      dot += it->second * sense.weight;
    }
  }
  return norm_a > 0 && norm_b > 0 ? dot / std::sqrt(norm_a * norm_b) : 0;
}

// Without the database every estimate would quietly lose what it adds.
TEST(WordNetSensesTest, TheDatabaseIsInstalled) {
  EXPECT_TRUE(WordNetAvailable());
}

TEST(WordNetSensesTest, InflectedWordsHaveTheirBaseFormsSenses) {
  ASSERT_FALSE(Synsets("carpet").empty());
  EXPECT_EQ(Synsets("carpets"), Synsets("carpet"));    // a regular plural
  EXPECT_EQ(Synsets("knives"), NounSynsets("knife"));  // an irregular one
  EXPECT_EQ(Synsets("Dishes"), Synsets("dish"));
  EXPECT_EQ(Synsets("the carpet, please"), Synsets("carpet please"));
}

TEST(WordNetSensesTest, FunctionWordsAndUnknownWordsHaveNone) {
  EXPECT_TRUE(WordSenses("of the").empty());
  EXPECT_TRUE(WordSenses("xqzzvk").empty());
  EXPECT_TRUE(WordSenses("").empty());
}

TEST(WordNetSensesTest, RelatedThingsMeetAtTheirHypernyms) {
  // No letters in common, one kind of thing.
  EXPECT_GT(Relatedness("cleaver", "knife"), Relatedness("cleaver", "pillow"));
  EXPECT_GT(Relatedness("bedroom", "living room"),
            Relatedness("bedroom", "lawn mower"));
  EXPECT_GT(Relatedness("vacuum cleaner", "washing machine"),
            Relatedness("vacuum cleaner", "banana"));
}

TEST(WordNetSensesTest, AKnownCompoundIsOneWord) {
  // "living room" is a room, not "living" and a "room"; its plural too.
  EXPECT_EQ(Synsets("living rooms"), Synsets("living room"));
  // In the other order they are two words, with the senses of both.
  EXPECT_LT(Synsets("living room").size(), Synsets("room living").size());
}

TEST(WordNetSensesTest, ManyThreadsGetTheSameAnswers) {
  const std::vector<std::string> texts = {
      "chopping vegetables",       "washing the dishes",    "ironing shirts",
      "mopping the kitchen floor", "a sharp kitchen knife", "glass bowls"};
  std::vector<std::vector<std::string>> serial;
  for (const std::string& text : texts) serial.push_back(Synsets(text));
  std::vector<std::thread> threads;
  std::vector<int> mismatches(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 20; ++round) {
        for (size_t i = 0; i < texts.size(); ++i) {
          // Distinct texts each round, so that the database is read again.
          const std::string text = texts[(i + t) % texts.size()];
          if (Synsets(text) != serial[(i + t) % texts.size()]) {
            ++mismatches[t];
          }
          Synsets(text + " " + std::to_string(round * 4 + t));
        }
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(mismatches[t], 0) << "thread " << t;
}

}  // namespace
}  // namespace taaco
