#include "common/core/text/wordnet_senses.h"

#include <wn.h>

#include <algorithm>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/types/span.h"
#include "common/core/text/content_words.h"

namespace taaco {
namespace {

// WordNet's C library keeps its open files and result buffers in globals.
ABSL_CONST_INIT absl::Mutex library_mutex(absl::kConstInit);
absl::Mutex& LibraryMutex() { return library_mutex; }

bool OpenedLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  static const bool opened = wninit() == 0;
  return opened;
}

// Reading the database is a binary search over a text file, so what was
// read is kept: words' lemmas and index entries by (word, part of speech),
// synsets' hypernyms by (part of speech, offset). The hypernyms are bounded
// by WordNet's size (118,000 synsets); the words by callers' texts, so they
// are forgotten when there are too many (ForgetWordsIfFullLocked).
constexpr size_t kMaxRememberedWords = 200000;
struct Synset {
  int pos = 0;
  long offset = 0;
  bool operator==(const Synset& other) const {
    return pos == other.pos && offset == other.offset;
  }
  template <typename H>
  friend H AbslHashValue(H h, const Synset& synset) {
    return H::combine(std::move(h), synset.pos, synset.offset);
  }
};
struct DatabaseCache {
  absl::flat_hash_map<std::pair<std::string, int>, std::optional<std::string>>
      lemmas;
  absl::flat_hash_map<std::pair<std::string, int>, std::vector<long>> senses;
  absl::flat_hash_map<Synset, std::vector<Synset>> hypernyms;
};
DatabaseCache& CacheLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  static auto* cache = new DatabaseCache();
  return *cache;
}

// Called only where no reference into the word caches is held: once per
// WordSenses call, before its lookups.
void ForgetWordsIfFullLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  DatabaseCache& cache = CacheLocked();
  if (cache.lemmas.size() + cache.senses.size() >= kMaxRememberedWords) {
    cache.lemmas.clear();
    cache.senses.clear();
  }
}

// The synset offsets of `lemma`'s senses as `pos`, most frequent first.
const std::vector<long>& SenseOffsetsLocked(const std::string& lemma, int pos)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  auto [it, inserted] = CacheLocked().senses.try_emplace({lemma, pos});
  if (!inserted) return it->second;
  std::vector<char> buffer(lemma.begin(), lemma.end());
  buffer.push_back('\0');
  if (IndexPtr index = index_lookup(buffer.data(), pos); index != nullptr) {
    it->second.assign(index->offset, index->offset + index->off_cnt);
    free_index(index);
  }
  return it->second;
}

const std::vector<Synset>& HypernymsLocked(const Synset& synset)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  auto [it, inserted] = CacheLocked().hypernyms.try_emplace(synset);
  if (!inserted) return it->second;
  char empty[] = "";
  if (SynsetPtr read = read_synset(synset.pos, synset.offset, empty);
      read != nullptr) {
    for (int i = 0; i < read->ptrcount; ++i) {
      if (read->ptrtyp[i] == HYPERPTR || read->ptrtyp[i] == INSTANCE) {
        it->second.push_back({read->ppos[i], read->ptroff[i]});
      }
    }
    free_synset(read);
  }
  return it->second;
}

// WordNet's regular inflections (its morphology's detachment rules), tried
// before the library's morphstr, which reads every sense of each candidate
// and takes about a millisecond a word; morphstr still answers for the
// irregular forms ("knives", "ran").
std::optional<std::string> RegularBaseLocked(const std::string& word, int pos)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  struct Rule {
    const char* suffix;
    const char* ending;
  };
  static constexpr Rule kNounRules[] = {
      {"s", ""},      {"ses", "s"},   {"xes", "x"},   {"zes", "z"},
      {"ches", "ch"}, {"shes", "sh"}, {"men", "man"}, {"ies", "y"}};
  static constexpr Rule kVerbRules[] = {{"s", ""},    {"ies", "y"}, {"es", "e"},
                                        {"es", ""},   {"ed", "e"},  {"ed", ""},
                                        {"ing", "e"}, {"ing", ""}};
  for (const Rule& rule : pos == NOUN ? absl::MakeConstSpan(kNounRules)
                                      : absl::MakeConstSpan(kVerbRules)) {
    const absl::string_view suffix = rule.suffix;
    if (word.size() <= suffix.size() + 1 || !absl::EndsWith(word, suffix)) {
      continue;
    }
    std::string base = absl::StrCat(
        absl::string_view(word).substr(0, word.size() - suffix.size()),
        rule.ending);
    if (!SenseOffsetsLocked(base, pos).empty()) return base;
  }
  return std::nullopt;
}

// The word itself if WordNet lists it as `pos`, else its first base form
// that WordNet lists ("knives" -> "knife", "vacuuming" -> "vacuum").
std::optional<std::string> LemmaLocked(const std::string& word, int pos)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  DatabaseCache& cache = CacheLocked();
  if (auto it = cache.lemmas.find({word, pos}); it != cache.lemmas.end()) {
    return it->second;
  }
  std::optional<std::string> lemma;
  if (!SenseOffsetsLocked(word, pos).empty()) {
    lemma = word;
  } else if (std::optional<std::string> regular =
                 RegularBaseLocked(word, pos)) {
    lemma = std::move(regular);
  } else {
    std::vector<char> buffer(word.begin(), word.end());
    buffer.push_back('\0');
    for (char* base = morphstr(buffer.data(), pos); base != nullptr;
         base = morphstr(nullptr, pos)) {
      if (!SenseOffsetsLocked(base, pos).empty()) {
        lemma = std::string(base);
        break;
      }
    }
  }
  cache.lemmas.emplace(std::make_pair(word, pos), lemma);
  return lemma;
}

// The compound of two words as WordNet lists it, the second word in its
// base form if need be ("living rooms" -> "living_room"). The library's
// morphstr is not asked about the pair: it is the slow path (see
// RegularBaseLocked).
std::optional<std::string> CompoundLocked(const std::string& first,
                                          const std::string& second)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  std::string compound = absl::StrCat(first, "_", second);
  if (!SenseOffsetsLocked(compound, NOUN).empty()) return compound;
  // "rooms" is a noun of its own, so a regular plural is tried before the
  // lemma.
  for (const std::optional<std::string>& base :
       {RegularBaseLocked(second, NOUN), LemmaLocked(second, NOUN)}) {
    if (!base.has_value() || *base == second) continue;
    compound = absl::StrCat(first, "_", *base);
    if (!SenseOffsetsLocked(compound, NOUN).empty()) return compound;
  }
  return std::nullopt;
}

// Adds the senses of `lemma` as `pos` and their hypernyms to `out`, keeping
// each synset's largest weight.
void AddSensesLocked(const std::string& lemma, int pos,
                     const WordSenseOptions& options,
                     absl::flat_hash_map<std::string, double>& out)
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(LibraryMutex()) {
  const std::vector<long>& offsets = SenseOffsetsLocked(lemma, pos);
  const int senses =
      std::min<int>(options.senses_per_word, static_cast<int>(offsets.size()));
  for (int sense = 0; sense < senses; ++sense) {
    std::vector<Synset> level = {{pos, offsets[sense]}};
    double weight = 1.0 / (sense + 1);
    const int max_depth =
        pos == VERB ? options.verb_hypernym_depth : options.hypernym_depth;
    for (int depth = 0; depth <= max_depth && !level.empty(); ++depth) {
      std::vector<Synset> above;
      for (const Synset& synset : level) {
        double& kept =
            out[absl::StrCat(synset.pos == NOUN ? "n:" : "v:", synset.offset)];
        kept = std::max(kept, weight);
        const std::vector<Synset>& hypernyms = HypernymsLocked(synset);
        above.insert(above.end(), hypernyms.begin(), hypernyms.end());
      }
      level = std::move(above);
      weight *= options.hypernym_decay;
    }
  }
}

}  // namespace

bool WordNetAvailable() {
  absl::MutexLock lock(&LibraryMutex());
  return OpenedLocked();
}

std::vector<WordSense> WordSenses(absl::string_view text,
                                  const WordSenseOptions& options) {
  const std::vector<std::string> words = ContentWords(text);
  absl::MutexLock lock(&LibraryMutex());
  if (!OpenedLocked()) return {};
  ForgetWordsIfFullLocked();
  absl::flat_hash_map<std::string, double> weights;
  for (size_t i = 0; i < words.size(); ++i) {
    // A compound WordNet knows is one word: "vacuum cleaner" is an
    // appliance, not a vacuum and a person who cleans.
    if (i + 1 < words.size()) {
      if (std::optional<std::string> compound =
              CompoundLocked(words[i], words[i + 1])) {
        AddSensesLocked(*compound, NOUN, options, weights);
        ++i;
        continue;
      }
    }
    for (int pos : {NOUN, VERB}) {
      if (std::optional<std::string> lemma = LemmaLocked(words[i], pos)) {
        AddSensesLocked(*lemma, pos, options, weights);
      }
    }
  }
  std::vector<WordSense> senses;
  senses.reserve(weights.size());
  for (auto& [synset, weight] : weights) {
    senses.push_back({synset, weight});
  }
  std::sort(senses.begin(), senses.end(),
            [](const WordSense& a, const WordSense& b) {
              return a.synset < b.synset;
            });
  return senses;
}

}  // namespace taaco
