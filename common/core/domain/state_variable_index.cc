#include "common/core/domain/state_variable_index.h"

#include "common/util/text_normalization.h"

namespace taaco {

StateVariableIndex::StateVariableIndex(const Vocabulary& vocabulary) {
  // Normalized names first, keeping the first of any that collide (as
  // StateIndex's scan does); then each name as given, to the index its
  // normalized form has.
  for (size_t i = 0; i < vocabulary.state_variables.size(); ++i) {
    by_name_.try_emplace(NormalizeText(vocabulary.state_variables[i]),
                         static_cast<int>(i));
  }
  for (const std::string& name : vocabulary.state_variables) {
    // A copy: an insertion may rehash, and a reference into the map would
    // then dangle while the new entry is built.
    const int index = by_name_.at(NormalizeText(name));
    by_name_.try_emplace(name, index);
  }
}

int StateVariableIndex::Find(absl::string_view name) const {
  if (auto it = by_name_.find(name); it != by_name_.end()) return it->second;
  auto it = by_name_.find(NormalizeText(name));
  return it != by_name_.end() ? it->second : -1;
}

}  // namespace taaco
