#include "common/core/model/served_model.h"

#include "absl/strings/str_cat.h"
#include "common/core/nn/row_l2_normalize.h"
#include "common/util/status_macros.h"

namespace taaco {

absl::StatusOr<std::unique_ptr<const ServedModel>> ServedModel::Load(
    const std::string& blob, const TextEmbedder* embedder,
    const kernels::Kernels& kernels) {
  ASSIGN_OR_RETURN(const ModelSnapshot snapshot, DecodeModelSnapshot(blob));
  return FromSnapshot(snapshot, embedder, kernels);
}

absl::StatusOr<std::unique_ptr<const ServedModel>> ServedModel::FromSnapshot(
    const ModelSnapshot& snapshot, const TextEmbedder* embedder,
    const kernels::Kernels& kernels) {
  RETURN_IF_ERROR(CheckSameEmbedder(snapshot, embedder));
  return std::unique_ptr<const ServedModel>(
      new ServedModel(snapshot, embedder, kernels));
}

ServedModel::ServedModel(const ModelSnapshot& snapshot,
                         const TextEmbedder* embedder,
                         const kernels::Kernels& kernels)
    : featurizer_(snapshot.config, snapshot.vocabulary, embedder),
      embedder_name_(snapshot.embedder_name) {
  const nn::TaacoNetwork<float>& network = snapshot.network;
  if (snapshot.config.use_concepts) {
    nn::Matrix<float> projected_concepts;
    if (snapshot.concept_texts.rows() > 0) {
      network.ProjectTexts(snapshot.concept_texts, projected_concepts);
    }
    inference_ = std::make_unique<const nn::InferenceNetwork>(
        network, &projected_concepts, kernels);
  } else {
    item_text_projection_ = network.embedding().text_projection();
    inference_ =
        std::make_unique<const nn::InferenceNetwork>(network, nullptr, kernels);
  }
}

absl::StatusOr<Prediction> ServedModel::Predict(
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores, int num_explanations) const {
  ASSIGN_OR_RETURN(const ModelSample sample,
                   featurizer_.Featurize(task, state, scores));
  return PredictSample(sample, task, state, num_explanations, {});
}

absl::StatusOr<Prediction> ServedModel::Predict(
    const Task& task, const std::vector<StateValue>& state,
    const std::vector<double>& pair_scores, int num_explanations,
    absl::Span<const double> pair_uncertainty) const {
  if (!pair_uncertainty.empty() &&
      pair_uncertainty.size() != pair_scores.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(pair_uncertainty.size(), " pair uncertainties for ",
                     pair_scores.size(), " pair scores"));
  }
  ASSIGN_OR_RETURN(const ModelSample sample,
                   featurizer_.Featurize(task, state, pair_scores));
  return PredictSample(sample, task, state, num_explanations, pair_uncertainty);
}

Prediction ServedModel::PredictSample(
    const ModelSample& sample, const Task& task,
    const std::vector<StateValue>& state, int num_explanations,
    absl::Span<const double> pair_uncertainty) const {
  nn::InferenceNetwork::Output output;
  if (featurizer_.config().use_concepts) {
    inference_->Forward(sample.tokens, output);
  } else {
    // The items' own texts, projected and normalized as
    // TokenEmbedding::ProjectTexts does.
    nn::Matrix<float> projected, normalized;
    Eigen::VectorXf norms;
    item_text_projection_.Forward(sample.own_texts, projected);
    nn::RowL2NormalizeForward<float>(projected, normalized, norms);
    inference_->Forward(sample.tokens, normalized, output);
  }
  Prediction prediction =
      MakePrediction(sample, task, state, featurizer_.vocabulary(),
                     output.logits, output.out_attention, num_explanations);
  if (!pair_uncertainty.empty()) {
    DiscountEstimatedScores(
        EstimatedShare(sample, output.out_attention, pair_uncertainty),
        prediction);
  }
  return prediction;
}

}  // namespace taaco
