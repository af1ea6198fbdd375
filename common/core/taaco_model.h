#ifndef TAACO_COMMON_CORE_TAACO_MODEL_H_
#define TAACO_COMMON_CORE_TAACO_MODEL_H_

#include <array>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "common/core/concept_score_table.h"
#include "common/core/inference_network.h"
#include "common/core/model_config.h"
#include "common/core/network_batch.h"
#include "common/core/taaco_network.h"
#include "common/core/task_types.h"
#include "common/core/text_embedder.h"

namespace taaco {

// One explanation of a prediction: the token the final layer's <OUT>
// attended to, with p = 1 - exp(-w).
struct ExplanationItem {
  bool is_state = false;
  ConceptPair pair;            // when !is_state (concept empty in the
                               // no-concepts ablation)
  std::string state_variable;  // when is_state
  double probability = 0;
  std::string sentence;
};

struct Prediction {
  Adaptation adaptation = Adaptation::kDoNow;
  std::array<double, kNumAdaptations> probabilities{};
  std::vector<ExplanationItem> explanations;  // best first
};

struct TrainingReport {
  int epochs = 0;
  double final_loss = 0;
  double final_classification_loss = 0;
  double train_accuracy = 0;  // without dropout, on the datapoints as given
  int datapoints = 0;
  int unmatched_explanations = 0;  // named pairs with no matching token
  double seconds = 0;
};

// "electric drill is an object that can easily hurt someone without
// intending to".
std::string ExplanationSentence(const ConceptPair& pair);

// A user's TAACo model: vocabulary, configuration and trained network.
class TaacoModel {
 public:
  // A fresh, untrained model. `embedder` embeds the vocabulary's concept
  // texts now (and item texts in the no-concepts ablation, whenever asked);
  // it must outlive the model.
  static absl::StatusOr<std::unique_ptr<TaacoModel>> Create(
      const ModelConfig& config, const Vocabulary& vocabulary,
      const TextEmbedder& embedder);

  // The (type, item, concept) pairs whose scores a task needs, in token
  // order (empty in the no-concepts ablation).
  std::vector<ConceptPair> RequiredScores(const Task& task) const;

  // Trains from scratch on the datapoints (as ExpandForTraining makes them).
  // Missing scores are an error. `conflicts` constrain the random state
  // completion of config.state_augmentation.
  absl::StatusOr<TrainingReport> Train(
      const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
      const std::vector<StateConflict>& conflicts = DefaultStateConflicts());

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
  absl::StatusOr<Prediction> Predict(const Task& task,
                                     const std::vector<StateValue>& state,
                                     const std::vector<double>& pair_scores,
                                     int num_explanations = 3) const;

  // Versioned, checksummed bytes holding config, vocabulary, concept
  // embeddings and weights. Load gives bit-identical predictions.
  // FAILED_PRECONDITION for a model loaded with ModelUse::kPredictOnly.
  absl::StatusOr<std::string> Serialize() const;
  // kPredictOnly keeps only what Predict reads (the packed half-float
  // encoder, not the float weights): about half the memory (457 KB resident
  // a model in model_benchmark's 1,000 served models, against about 835 KB
  // with the float weights), for a service holding thousands of users'
  // models. Such a model cannot be trained or saved.
  enum class ModelUse { kTrainAndPredict, kPredictOnly };
  // Turns this model into a predict-only one (e.g. once it is saved).
  void ReleaseTrainingState();
  // `embedder` is needed only for no-concepts models (item texts).
  // Predict runs on `kernels` (the process's unless a test compares
  // levels); they must outlive the model.
  static absl::StatusOr<std::unique_ptr<TaacoModel>> Deserialize(
      const std::string& bytes, const TextEmbedder* embedder,
      ModelUse use = ModelUse::kTrainAndPredict,
      const kernels::Kernels& kernels = kernels::ActiveKernels());

  const ModelConfig& config() const { return config_; }
  const Vocabulary& vocabulary() const { return vocabulary_; }
  const std::string& embedder_name() const { return embedder_name_; }
  int64_t NumParameters() { return network_.NumParameters(); }
  // Mutable access (tests) drops the cached concept projection and the
  // packed encoder: Predict then runs the float network itself. Not for
  // predict-only models.
  nn::TaacoNetwork<float>& network() {
    if (predict_only_) std::abort();
    projected_concepts_.resize(0, 0);
    inference_.reset();
    for (nn::Param<float>* param : network_.Params()) {
      if (param->grad.size() != param->value.size()) {
        param->grad.setZero(param->value.rows(), param->value.cols());
      }
    }
    return network_;
  }

  // What each token stands for, parallel to a featurized sample's tokens.
  struct TokenOrigin {
    nn::TokenKind kind = nn::TokenKind::kOut;
    ComponentType type = ComponentType::kAction;
    int item_index = -1;  // into the task's Items(type)
    int concept_index = -1;
    int state_index = -1;
  };
  struct Sample {
    std::vector<nn::TokenSpec> tokens;  // <OUT> first
    std::vector<TokenOrigin> origins;
    int first_state_token = 0;
    nn::Matrix<float> own_texts;  // item embeddings (no-concepts only)
  };

  // Featurizes one (task, state); public for tests and benchmarks.
  absl::StatusOr<Sample> Featurize(const Task& task,
                                   const std::vector<StateValue>& state,
                                   const ConceptScoreTable& scores) const;
  // Builds a batch of samples; `pad_to` > 0 pads every sample to that many
  // rows (for the masked-equals-packed check); `text_storage` receives the
  // combined text table when samples bring their own texts.
  nn::NetworkBatch<float> MakeBatch(const std::vector<const Sample*>& samples,
                                    int pad_to,
                                    nn::Matrix<float>& text_storage) const;

 private:
  TaacoModel() = default;
  using ScoreLookup = absl::FunctionRef<std::optional<double>(
      int pair_index, ComponentType type, const std::string& item,
      const std::string& concept_text)>;
  absl::StatusOr<Sample> FeaturizeWith(const Task& task,
                                       const std::vector<StateValue>& state,
                                       ScoreLookup scores) const;
  size_t CountPairs(const Task& task) const;
  static size_t CountItems(const Task& task);
  // `task` and `state` are what `sample` was featurized from.
  absl::StatusOr<Prediction> PredictSample(const Sample& sample,
                                           const Task& task,
                                           const std::vector<StateValue>& state,
                                           int num_explanations) const;
  absl::Status InitTextTable(const TextEmbedder& embedder);
  int ConceptRow(ComponentType type, int concept_index) const {
    return concept_row_offset_[static_cast<int>(type)] + concept_index;
  }
  float StateTokenValue(StateValue value) const {
    if (config_.state_true_only) return value == StateValue::kTrue ? 1.f : 0.f;
    return static_cast<float>(static_cast<int>(value));
  }
  std::vector<int> ExplanationPositions(const Sample& sample,
                                        const Datapoint& datapoint,
                                        int& unmatched) const;

  ModelConfig config_;
  Vocabulary vocabulary_;
  std::string embedder_name_;
  const TextEmbedder* embedder_ = nullptr;
  nn::Matrix<float> concept_texts_;  // one row per vocabulary concept
  std::array<int, kNumComponentTypes> concept_row_offset_{};
  nn::TaacoNetwork<float> network_;
  // For Predict, rebuilt after training and loading: concept_texts_
  // through the trained projection, and the network repacked.
  nn::Matrix<float> projected_concepts_;
  std::unique_ptr<nn::InferenceNetwork> inference_;
  const kernels::Kernels* kernels_ = &kernels::ActiveKernels();
  bool predict_only_ = false;
  void PrepareForPrediction();
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TAACO_MODEL_H_
