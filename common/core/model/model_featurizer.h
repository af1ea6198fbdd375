#ifndef TAACO_COMMON_CORE_MODEL_MODEL_FEATURIZER_H_
#define TAACO_COMMON_CORE_MODEL_MODEL_FEATURIZER_H_

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"
#include "common/core/nn/network_batch.h"
#include "common/core/nn/nn_tensor.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

// What one token of a featurized sample stands for.
struct TokenOrigin {
  nn::TokenKind kind = nn::TokenKind::kOut;
  ComponentType type = ComponentType::kAction;
  int item_index = -1;  // into the task's Items(type)
  int concept_index = -1;
  int state_index = -1;
};

// One (task, world state) as the network's input tokens.
struct ModelSample {
  std::vector<nn::TokenSpec> tokens;  // <OUT> first
  std::vector<TokenOrigin> origins;   // parallel to tokens
  int first_state_token = 0;
  nn::Matrix<float> own_texts;  // item embeddings (no-concepts only)
};

// The vocabulary's concept texts, every type's in turn: the rows concept
// tokens index.
std::vector<std::string> ConceptTokenTexts(const Vocabulary& vocabulary);

// Task + concept scores + world state -> tokens, for one vocabulary and
// configuration. Concept tokens index the vocabulary's concept texts in
// ConceptTokenTexts() order; in the no-concepts ablation they index the
// sample's own item texts.
class ModelFeaturizer {
 public:
  // `item_embedder` embeds item texts in the no-concepts ablation (may be
  // null otherwise) and must outlive the featurizer.
  ModelFeaturizer(const ModelConfig& config, const Vocabulary& vocabulary,
                  const TextEmbedder* item_embedder);

  const ModelConfig& config() const { return config_; }
  const Vocabulary& vocabulary() const { return vocabulary_; }

  // The (type, item, concept) pairs whose scores a task needs, in token
  // order (empty in the no-concepts ablation).
  std::vector<ConceptPair> RequiredScores(const Task& task) const;
  // What the tasks of `feedback` need together, each pair once.
  std::vector<ConceptPair> RequiredScores(
      const std::vector<TaskFeedback>& feedback) const;

  // One value per vocabulary state variable. Missing scores are NOT_FOUND.
  absl::StatusOr<ModelSample> Featurize(const Task& task,
                                        const std::vector<StateValue>& state,
                                        const ConceptScoreTable& scores) const;
  // The same with the scores given by position, parallel to
  // RequiredScores(task).
  absl::StatusOr<ModelSample> Featurize(
      const Task& task, const std::vector<StateValue>& state,
      const std::vector<double>& pair_scores) const;

  // The tokens a datapoint's explanations name; `unmatched` counts named
  // pairs with no matching token.
  std::vector<int> ExplanationPositions(const ModelSample& sample,
                                        const Datapoint& datapoint,
                                        int& unmatched) const;

  // A state fact's token value.
  float StateTokenValue(StateValue value) const {
    if (config_.state_true_only) return value == StateValue::kTrue ? 1.f : 0.f;
    return static_cast<float>(static_cast<int>(value));
  }

 private:
  using ScoreLookup = absl::FunctionRef<std::optional<double>(
      int pair_index, ComponentType type, const std::string& item,
      const std::string& concept_text)>;
  absl::StatusOr<ModelSample> FeaturizeWith(
      const Task& task, const std::vector<StateValue>& state,
      ScoreLookup scores) const;
  absl::Status AddItemTokens(const Task& task, ModelSample& sample) const;
  size_t CountPairs(const Task& task) const;
  int ConceptRow(ComponentType type, int concept_index) const {
    return concept_row_offset_[static_cast<int>(type)] + concept_index;
  }

  ModelConfig config_;
  Vocabulary vocabulary_;
  const TextEmbedder* item_embedder_;
  std::array<int, kNumComponentTypes> concept_row_offset_{};
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_MODEL_FEATURIZER_H_
