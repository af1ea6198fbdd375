#ifndef TAACO_COMMON_CORE_MODEL_MODEL_CONFIG_H_
#define TAACO_COMMON_CORE_MODEL_MODEL_CONFIG_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace taaco {

// Everything that shapes and trains a user's model. The initializers are
// our tuned default configuration.
struct ModelConfig {
  // Network.
  int part_width = 32;  // each third of a token; model width 3x
  // Three layers and four heads rather than the paper's two and two: the
  // final layer's attention is tied to explanations, and one free layer
  // before it was too little to tell which state facts matter to a task
  // (taaco-eval, complete states: 0.66 -> 0.71; README).
  int heads = 4;
  int layers = 3;
  int ff_width = 128;
  double dropout = 0.3;
  // false: the "no concepts" ablation, one token per component item built
  // from the item text's language embedding.
  bool use_concepts = true;

  // Training.
  int max_epochs = 100;
  double learning_rate = 1e-3;
  int batch_size = 16;
  double explanation_weight = 20.0;
  // Probability, per datapoint and epoch, that its unknown state variables
  // are drawn at random (respecting conflicts) instead of left unknown.
  // Feedback names only the facts that matter; a robot's state is complete,
  // so the model must learn to ignore facts that feedback left unknown.
  double state_augmentation = 0.5;
  // State tokens carry 1 for a true fact and 0 otherwise: a level applies
  // when one of its conditions is true, so "false" and "unknown" mean the
  // same to the label, and a robot's complete state then differs from
  // feedback's partial one only by its irrelevant true facts.
  bool state_true_only = true;
  // Stop when the epoch's mean training loss has not improved by 1% for
  // this many epochs; 0 trains all max_epochs.
  int early_stop_patience = 0;
  // Anneal the learning rate to zero along a half cosine over max_epochs.
  bool cosine_decay = false;
  // The first training from a population prior's weights
  // (ModelTrainer::FromPrior) pulls every weight towards the prior's after
  // each step, by learning rate x this / steps per epoch x the gap: fitted
  // to ten tasks with no pull, a model forgets what the population taught
  // it (docs/evaluation.md, "Staying near the prior").
  double prior_anchor = 20;
  uint64_t seed = 1;

  // Our tuned default (fast enough to retrain online).
  static ModelConfig Default();
  // The paper's configuration as the authors' code trains it: two layers,
  // two heads, feed-forward 2048, 1700 epochs at lr 1e-4, every unknown
  // fact drawn at random in every batch, facts as 0/1.
  static ModelConfig Paper();

  // "key=value" pairs separated by spaces; Parse reads them back.
  std::string ToString() const;
  // Only the fields a stored model is read and answered with (network
  // shape, input encoding), as a model blob carries them: a field that only
  // shapes training, added in a later release, then never stops a replica
  // of an earlier one from reading the models a newer one trains (every
  // release parses its known fields strictly). The full configuration is
  // kept with each version's metadata instead.
  std::string StoredModelString() const;
  static absl::StatusOr<ModelConfig> Parse(const std::string& text);
  // This configuration with the "key=value" pairs of `text` applied.
  absl::StatusOr<ModelConfig> WithOverrides(const std::string& text) const;

 private:
  std::string FieldsToString(bool stored_model_only) const;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_MODEL_CONFIG_H_
