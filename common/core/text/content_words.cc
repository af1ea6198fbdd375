#include "common/core/text/content_words.h"

#include <libstemmer.h>

#include <memory>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"

namespace taaco {
namespace {

bool IsFunctionWord(absl::string_view word) {
  static const auto* const kWords = new absl::flat_hash_set<absl::string_view>(
      {"a",    "an",   "and",  "any",  "are",   "as",    "at",   "be",
       "by",   "for",  "from", "her",  "his",   "in",    "into", "is",
       "it",   "its",  "my",   "of",   "off",   "on",    "onto", "or",
       "our",  "out",  "some", "the",  "their", "them",  "to",   "up",
       "with", "your", "down", "over", "after", "before"});
  return kWords->contains(word);
}

struct StemmerDeleter {
  void operator()(sb_stemmer* stemmer) const { sb_stemmer_delete(stemmer); }
};

// A Snowball stemmer keeps its work buffer inside: one per thread.
sb_stemmer* ThreadStemmer() {
  thread_local const std::unique_ptr<sb_stemmer, StemmerDeleter> stemmer(
      sb_stemmer_new("english", "UTF_8"));
  return stemmer.get();
}

}  // namespace

std::vector<std::string> ContentWords(absl::string_view text) {
  std::vector<std::string> words;
  std::string word;
  auto flush = [&] {
    if (!word.empty() && !IsFunctionWord(word)) words.push_back(word);
    word.clear();
  };
  for (char c : text) {
    if (absl::ascii_isalnum(static_cast<unsigned char>(c))) {
      word.push_back(absl::ascii_tolower(static_cast<unsigned char>(c)));
    } else {
      flush();
    }
  }
  flush();
  return words;
}

std::vector<std::string> ContentWordStems(absl::string_view text) {
  std::vector<std::string> stems = ContentWords(text);
  sb_stemmer* stemmer = ThreadStemmer();
  if (stemmer == nullptr) return stems;  // out of memory: the words as they are
  for (std::string& word : stems) {
    const sb_symbol* stem = sb_stemmer_stem(
        stemmer, reinterpret_cast<const sb_symbol*>(word.data()),
        static_cast<int>(word.size()));
    if (stem != nullptr) {
      word.assign(reinterpret_cast<const char*>(stem),
                  sb_stemmer_length(stemmer));
    }
  }
  return stems;
}

}  // namespace taaco
