#ifndef TAACO_TOOLS_EVAL_POPULATION_PRIOR_H_
#define TAACO_TOOLS_EVAL_POPULATION_PRIOR_H_

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_snapshot.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/text_embedder.h"

namespace taaco::eval {

// One person's feedback and vocabulary, as the prior pools them.
struct PriorContributor {
  std::string name;
  const Vocabulary* vocabulary;
  const std::vector<TaskFeedback>* feedback;
};

// Population models for the evaluation, trained once per (evaluated
// persona, seed) on every task of the contributors other than that persona
// (the evaluated persona's own data is never in its prior), under the union
// of their vocabularies. Thread-safe: the first job that needs a prior
// trains it, others wait for it.
class PopulationPriors {
 public:
  // `contributors` and `scores` must outlive this object.
  PopulationPriors(std::vector<PriorContributor> contributors,
                   const ModelConfig& config, const ConceptScoreTable& scores,
                   const TextEmbedder& embedder);

  absl::StatusOr<const ModelSnapshot*> Get(const std::string& persona,
                                           int seed);

 private:
  struct Entry {
    std::once_flag once;
    absl::StatusOr<std::unique_ptr<ModelTrainer>> trainer =
        absl::UnknownError("not trained");
  };
  absl::StatusOr<std::unique_ptr<ModelTrainer>> Train(
      const std::string& persona, int seed) const;

  const std::vector<PriorContributor> contributors_;
  const ModelConfig config_;
  const ConceptScoreTable& scores_;
  const TextEmbedder& embedder_;
  std::mutex mutex_;
  std::map<std::pair<std::string, int>, std::unique_ptr<Entry>> entries_;
};

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_POPULATION_PRIOR_H_
