#include "common/core/domain/concept_score_table.h"

#include "absl/strings/str_cat.h"
#include "common/util/text_normalization.h"

namespace taaco {

std::string ConceptScoreTable::Key(ComponentType type, absl::string_view item,
                                   absl::string_view concept_text) {
  // '\x1f' (unit separator) never occurs in normalized text.
  return absl::StrCat(static_cast<int>(type), "\x1f", NormalizeText(item),
                      "\x1f", NormalizeText(concept_text));
}

void ConceptScoreTable::Set(ComponentType type, absl::string_view item,
                            absl::string_view concept_text, double score) {
  scores_[Key(type, item, concept_text)] = score;
}

std::optional<double> ConceptScoreTable::Find(
    ComponentType type, absl::string_view item,
    absl::string_view concept_text) const {
  auto it = scores_.find(Key(type, item, concept_text));
  if (it == scores_.end()) return std::nullopt;
  return it->second;
}

}  // namespace taaco
