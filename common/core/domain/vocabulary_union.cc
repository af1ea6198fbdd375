#include "common/core/domain/vocabulary_union.h"

#include <algorithm>
#include <string>

namespace taaco {

Vocabulary UnionVocabulary(const std::vector<const Vocabulary*>& vocabularies) {
  Vocabulary out;
  auto add = [](std::vector<std::string>& to, const std::string& text) {
    if (std::find(to.begin(), to.end(), text) == to.end()) to.push_back(text);
  };
  for (const Vocabulary* vocabulary : vocabularies) {
    for (ComponentType type : kAllComponentTypes) {
      for (const std::string& text : vocabulary->ConceptsOf(type)) {
        add(out.concepts[static_cast<int>(type)], text);
      }
    }
    for (const std::string& name : vocabulary->state_variables) {
      add(out.state_variables, name);
    }
  }
  return out;
}

}  // namespace taaco
