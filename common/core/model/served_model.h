#ifndef TAACO_COMMON_CORE_MODEL_SERVED_MODEL_H_
#define TAACO_COMMON_CORE_MODEL_SERVED_MODEL_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/kernels/kernels.h"
#include "common/core/model/model_featurizer.h"
#include "common/core/model/model_snapshot.h"
#include "common/core/model/prediction.h"
#include "common/core/nn/inference_network.h"
#include "common/core/nn/linear.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

// A trained model as a service holds it: immutable once built, so Predict
// calls share it across threads. It keeps only what Predict reads — the
// vocabulary and the packed inference network (about 415 KB resident per
// model in model_benchmark's 1,000 served models) — so it cannot be
// trained or saved; the blob it was loaded from is the saved form.
class ServedModel {
 public:
  // `embedder` is needed only by no-concepts models (item texts); when
  // given, it must be the one the model was trained with. Predict runs on
  // `kernels` (the process's unless a test compares levels). Both must
  // outlive the model.
  static absl::StatusOr<std::unique_ptr<const ServedModel>> Load(
      const std::string& blob, const TextEmbedder* embedder,
      const kernels::Kernels& kernels = kernels::ActiveKernels());
  static absl::StatusOr<std::unique_ptr<const ServedModel>> FromSnapshot(
      const ModelSnapshot& snapshot, const TextEmbedder* embedder,
      const kernels::Kernels& kernels = kernels::ActiveKernels());

  const ModelConfig& config() const { return featurizer_.config(); }
  const Vocabulary& vocabulary() const { return featurizer_.vocabulary(); }
  const std::string& embedder_name() const { return embedder_name_; }

  // See ModelFeaturizer::RequiredScores.
  std::vector<ConceptPair> RequiredScores(const Task& task) const {
    return featurizer_.RequiredScores(task);
  }

  // The adaptation and the top `num_explanations` explanations (among the
  // concept tokens and the true state facts) for a task in a world state
  // (one value per vocabulary state variable).
  absl::StatusOr<Prediction> Predict(const Task& task,
                                     const std::vector<StateValue>& state,
                                     const ConceptScoreTable& scores,
                                     int num_explanations = 3) const;
  // The same with the scores given by position, parallel to
  // RequiredScores(task): what a service that fetched exactly those pairs
  // holds, with no table to build and no texts to normalize again.
  // `pair_uncertainty`, if not empty, is parallel too: each estimated
  // score's uncertainty in [0, 1] (0 for rated ones); the probabilities are
  // then discounted by how much the answer rests on them
  // (DiscountEstimatedScores).
  absl::StatusOr<Prediction> Predict(
      const Task& task, const std::vector<StateValue>& state,
      const std::vector<double>& pair_scores, int num_explanations = 3,
      absl::Span<const double> pair_uncertainty = {}) const;

 private:
  ServedModel(const ModelSnapshot& snapshot, const TextEmbedder* embedder,
              const kernels::Kernels& kernels);
  Prediction PredictSample(const ModelSample& sample, const Task& task,
                           const std::vector<StateValue>& state,
                           int num_explanations,
                           absl::Span<const double> pair_uncertainty) const;

  ModelFeaturizer featurizer_;
  std::string embedder_name_;
  // No-concepts models project each sample's item texts per call.
  nn::Linear<float> item_text_projection_;
  std::unique_ptr<const nn::InferenceNetwork> inference_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_SERVED_MODEL_H_
