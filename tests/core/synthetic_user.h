#ifndef TAACO_TESTS_CORE_SYNTHETIC_USER_H_
#define TAACO_TESTS_CORE_SYNTHETIC_USER_H_

#include <string>
#include <vector>

#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"

namespace taaco::testing {

// A small user built in code: the robot may handle non-fragile objects now,
// must only remind about fragile ones, and does everything later while the
// user is asleep. One concept ("is a fragile object") and one state variable
// ("user is asleep") decide everything.
struct SyntheticUser {
  Vocabulary vocabulary;
  std::vector<TaskFeedback> feedback;
  ConceptScoreTable scores;
};

SyntheticUser MakeSyntheticUser();

}  // namespace taaco::testing

#endif  // TAACO_TESTS_CORE_SYNTHETIC_USER_H_
