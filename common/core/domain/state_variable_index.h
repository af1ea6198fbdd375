#ifndef TAACO_COMMON_CORE_DOMAIN_STATE_VARIABLE_INDEX_H_
#define TAACO_COMMON_CORE_DOMAIN_STATE_VARIABLE_INDEX_H_

#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "common/core/domain/task_types.h"

namespace taaco {

// Vocabulary::StateIndex for one fixed vocabulary, for the Predict path: a
// request names every state variable, and StateIndex normalizes the whole
// vocabulary for each name. Here the names are normalized once; a name
// spelled exactly as in the vocabulary is found without normalizing it.
class StateVariableIndex {
 public:
  StateVariableIndex() = default;
  explicit StateVariableIndex(const Vocabulary& vocabulary);

  // What vocabulary.StateIndex(name) returns: -1 if `name` is none of the
  // state variables.
  int Find(absl::string_view name) const;

 private:
  absl::flat_hash_map<std::string, int> by_name_;  // as given and normalized
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_STATE_VARIABLE_INDEX_H_
