#ifndef TAACO_COMMON_CORE_DOMAIN_VOCABULARY_UNION_H_
#define TAACO_COMMON_CORE_DOMAIN_VOCABULARY_UNION_H_

#include <vector>

#include "common/core/domain/task_types.h"

namespace taaco {

// Every concept and state variable of the given vocabularies, each once, in
// the order first met: the vocabulary a population model pools people under.
Vocabulary UnionVocabulary(const std::vector<const Vocabulary*>& vocabularies);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_VOCABULARY_UNION_H_
