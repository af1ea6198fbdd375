#ifndef TAACO_TOOLS_EVAL_SEQUENTIAL_TRAINING_H_
#define TAACO_TOOLS_EVAL_SEQUENTIAL_TRAINING_H_

#include <functional>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/text_embedder.h"
#include "tools/eval/evaluation_runner.h"

namespace taaco::eval {

// Learning one task at a time, as a deployed model does: each new task's
// feedback is followed by a warm retrain over all tasks so far.

// taaco_incremental: the tasks arrive in `training`'s order; the retrains'
// seconds go to `record`, and so does what PromotionCheck (at `tolerance`)
// would have promoted, judged on `test_points`.
absl::Status TrainIncrementally(
    ModelTrainer& trainer, const std::vector<TaskFeedback>& training,
    const Vocabulary& vocabulary, const ConceptScoreTable& scores, int epochs,
    const std::vector<Datapoint>& test_points, double tolerance,
    const ModelConfig& config, const TextEmbedder& embedder, RunRecord& record);

// taaco_active: `count` tasks are chosen from `pool` by
// options.active_strategy, using only the model trained on the ones chosen
// before; their order goes to record.chosen_tasks.
// With `settled_from` (answers spaced apart, each settled before the next
// question), each pick uses a model it makes and trains in full on the
// tasks chosen so far.
absl::Status TrainActively(
    ModelTrainer& trainer, const std::vector<TaskFeedback>& pool, int count,
    const Vocabulary& vocabulary, const ConceptScoreTable& scores,
    const EvalOptions& options, const TextEmbedder& embedder, RunRecord& record,
    const std::function<absl::StatusOr<std::unique_ptr<ModelTrainer>>()>*
        settled_from = nullptr);

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_SEQUENTIAL_TRAINING_H_
