#ifndef TAACO_COMMON_CORE_MODEL_FLOAT_NETWORK_PREDICTION_H_
#define TAACO_COMMON_CORE_MODEL_FLOAT_NETWORK_PREDICTION_H_

#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_featurizer.h"
#include "common/core/model/model_snapshot.h"
#include "common/core/model/prediction.h"

namespace taaco {

// What a snapshot's float training network itself predicts, in full float
// arithmetic: the reference that ServedModel's packed inference network is
// checked and benchmarked against. `featurizer` must be the snapshot's.
absl::StatusOr<Prediction> PredictWithFloatNetwork(
    const ModelSnapshot& snapshot, const ModelFeaturizer& featurizer,
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores, int num_explanations);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_FLOAT_NETWORK_PREDICTION_H_
