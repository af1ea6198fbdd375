#ifndef TAACO_TESTS_CORE_SYNTHETIC_USER_H_
#define TAACO_TESTS_CORE_SYNTHETIC_USER_H_

#include <string>
#include <vector>

#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"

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

// A configuration that fits the synthetic user's feedback (no dropout, no
// state augmentation, 150 epochs of a small network).
ModelConfig OverfitConfig();

}  // namespace taaco::testing

#endif  // TAACO_TESTS_CORE_SYNTHETIC_USER_H_
