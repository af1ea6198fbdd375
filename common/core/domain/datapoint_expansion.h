#ifndef TAACO_COMMON_CORE_DOMAIN_DATAPOINT_EXPANSION_H_
#define TAACO_COMMON_CORE_DOMAIN_DATAPOINT_EXPANSION_H_

#include <cstdint>
#include <random>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/task_types.h"

namespace taaco {

// Expands feedback into training datapoints: one per condition of each
// conditional level (that condition true, earlier levels' conditions false,
// the rest unknown) plus one for the default level (every named condition
// false). Fails on a condition that is not a state variable.
absl::StatusOr<std::vector<Datapoint>> ExpandForTraining(
    const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary);

// Draws values for the unknown variables of `state`, uniformly among the
// complete assignments that respect `conflicts` and the known values. A
// state whose known values already conflict keeps its unknowns false.
void CompleteStateUniformly(std::vector<StateValue>& state,
                            const Vocabulary& vocabulary,
                            const std::vector<StateConflict>& conflicts,
                            std::mt19937_64& rng);

// The training datapoints with every unknown variable drawn by
// CompleteStateUniformly from `seed`: what a robot that knows its whole
// world state sees.
absl::StatusOr<std::vector<Datapoint>> ExpandForTesting(
    const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary,
    const std::vector<StateConflict>& conflicts, uint64_t seed);

// The label the preference levels give in a complete or partial world state:
// the first level any of whose conditions is true, else the default level.
Adaptation ResolveAdaptation(const TaskFeedback& feedback,
                             const Vocabulary& vocabulary,
                             const std::vector<StateValue>& state);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_DATAPOINT_EXPANSION_H_
