#ifndef TAACO_COMMON_CORE_TEXT_WORDNET_SENSES_H_
#define TAACO_COMMON_CORE_TEXT_WORDNET_SENSES_H_

#include <string>
#include <vector>

#include "absl/strings/string_view.h"

namespace taaco {

// A WordNet synset a text names, directly or as a hypernym of one it names.
struct WordSense {
  std::string synset;  // "n:03482252": part of speech and database offset
  double weight = 0;
};

// The defaults were chosen with ScoreEstimator's leave-one-component-out
// error (docs/evaluation.md, "The estimator").
struct WordSenseOptions {
  // Senses of each word, most frequent first (WordNet orders them so); the
  // n-th weighs 1/n.
  int senses_per_word = 3;
  // Hypernym levels followed above each noun sense, each level's weight
  // this share of the one below.
  int hypernym_depth = 15;
  double hypernym_decay = 0.9;
  // Hypernym levels above a verb's senses: none, since verbs meet too soon
  // ("clean" is above both "vacuum" and "dust").
  int verb_hypernym_depth = 0;
};

// What the English WordNet (Princeton WordNet 3.0, Debian's wordnet-base,
// read through its C library) knows about a short text's words: their
// senses as nouns and verbs, base forms found by WordNet's morphology
// ("vacuuming" -> vacuum, "knives" -> knife), two-word compounds read as one
// word where WordNet has them ("vacuum cleaner", "living room"), and the
// hypernyms of the noun senses, so that "cleaver" meets "knife" and "bedroom"
// meets "living room" at "room". Function words are skipped. Empty
// when the database cannot be opened. Thread-safe (the library is not:
// calls are serialized).
std::vector<WordSense> WordSenses(absl::string_view text,
                                  const WordSenseOptions& options = {});

// Whether the WordNet database opened.
bool WordNetAvailable();

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TEXT_WORDNET_SENSES_H_
