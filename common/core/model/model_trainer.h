#ifndef TAACO_COMMON_CORE_MODEL_MODEL_TRAINER_H_
#define TAACO_COMMON_CORE_MODEL_MODEL_TRAINER_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"
#include "common/core/model/model_featurizer.h"
#include "common/core/model/model_snapshot.h"
#include "common/core/nn/adam_optimizer.h"
#include "common/core/nn/network_batch.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

struct TrainingReport {
  int epochs = 0;
  double final_loss = 0;
  double final_classification_loss = 0;
  double train_accuracy = 0;  // without dropout, on the datapoints as given
  int datapoints = 0;
  int unmatched_explanations = 0;  // named pairs with no matching token
  double seconds = 0;
};

// How a training starts and how long it runs.
struct TrainingSchedule {
  // Continue from the current weights (a warm start: after new feedback,
  // or from a prior) instead of fresh ones from the configured seed.
  bool from_current_weights = false;
  // Epochs over the datapoints; 0: the configuration's max_epochs.
  int epochs = 0;
};

// Trains a user's TAACo network (float weights, Adam) and saves it as a
// model blob; ServedModel answers from what it saves.
class ModelTrainer {
 public:
  // A fresh, untrained model. `embedder` embeds the vocabulary's concept
  // texts now (and item texts in the no-concepts ablation, whenever asked);
  // it must outlive the trainer.
  static absl::StatusOr<std::unique_ptr<ModelTrainer>> Create(
      const ModelConfig& config, const Vocabulary& vocabulary,
      const TextEmbedder& embedder);
  // A saved model, to train again or to save unchanged. `embedder` is needed
  // only by no-concepts models; when given it must be the model's.
  static absl::StatusOr<std::unique_ptr<ModelTrainer>> FromBlob(
      const std::string& blob, const TextEmbedder* embedder);
  // A model for `vocabulary` that starts from a population model's weights:
  // every tensor is the prior's except the state-variable embedding, whose
  // rows are taken by name (variables the prior never saw start fresh);
  // concept texts are this vocabulary's, embedded by `embedder`, so
  // concepts the prior never saw are inputs like any other. The network's
  // shape and the embedder must be the prior's.
  static absl::StatusOr<std::unique_ptr<ModelTrainer>> FromPrior(
      const ModelSnapshot& prior, const ModelConfig& config,
      const Vocabulary& vocabulary, const TextEmbedder& embedder);

  // Trains on the datapoints (as ExpandForTraining makes them), from
  // scratch unless `schedule` says otherwise; a warm start continues the
  // optimizer's state too, if this trainer trained before. Missing scores are
  // an error. `conflicts` constrain the random state completion of
  // config.state_augmentation.
  absl::StatusOr<TrainingReport> Train(
      const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
      const std::vector<StateConflict>& conflicts = DefaultStateConflicts(),
      const TrainingSchedule& schedule = {});

  // The model blob (see EncodeModelSnapshot).
  std::string Serialize() const { return EncodeModelSnapshot(snapshot_); }
  // The trained model as it stands, e.g. for ServedModel::FromSnapshot.
  const ModelSnapshot& snapshot() const { return snapshot_; }

  const ModelFeaturizer& featurizer() const { return featurizer_; }
  const ModelConfig& config() const { return snapshot_.config; }
  const Vocabulary& vocabulary() const { return snapshot_.vocabulary; }
  int64_t NumParameters() { return snapshot_.network.NumParameters(); }

 private:
  friend class ModelTrainerTestPeer;
  struct Example;

  ModelTrainer(ModelSnapshot snapshot, const TextEmbedder* embedder);

  // See MakeSampleBatch.
  nn::NetworkBatch<float> MakeBatch(
      const std::vector<const ModelSample*>& samples,
      nn::Matrix<float>& text_storage) const;
  absl::StatusOr<std::vector<Example>> MakeExamples(
      const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
      TrainingReport& report) const;
  // Accuracy of the network, without dropout, on its own examples.
  double TrainAccuracy(const std::vector<Example>& examples) const;

  ModelSnapshot snapshot_;
  ModelFeaturizer featurizer_;
  // The optimizer's state after the last training, which a warm start
  // continues (none after Create, FromBlob or FromPrior).
  std::unique_ptr<nn::AdamOptimizer<float>> optimizer_;
  // After FromPrior, the network's starting weights, which its first
  // training is pulled towards (ModelConfig::prior_anchor); empty after.
  std::vector<nn::Matrix<float>> prior_weights_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_MODEL_TRAINER_H_
