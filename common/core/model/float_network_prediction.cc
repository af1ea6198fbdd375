#include "common/core/model/float_network_prediction.h"

#include "common/core/model/sample_batch.h"
#include "common/util/status_macros.h"

namespace taaco {

absl::StatusOr<Prediction> PredictWithFloatNetwork(
    const ModelSnapshot& snapshot, const ModelFeaturizer& featurizer,
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores, int num_explanations) {
  ASSIGN_OR_RETURN(const ModelSample sample,
                   featurizer.Featurize(task, state, scores));
  nn::Matrix<float> text_storage;
  const nn::NetworkBatch<float> batch = MakeSampleBatch(
      {&sample}, 0, snapshot.config.use_concepts,
      snapshot.network.shape().text_dim, snapshot.concept_texts, text_storage);
  nn::TaacoNetwork<float>::Output output;
  snapshot.network.Forward(batch, 0.0, nullptr, output);
  std::array<float, kNumAdaptations> logits;
  for (int c = 0; c < kNumAdaptations; ++c) logits[c] = output.logits(0, c);
  const nn::RowVector<float>& attention = output.out_attention[0];
  return MakePrediction(sample, task, state, featurizer.vocabulary(), logits,
                        absl::MakeConstSpan(attention.data(), attention.size()),
                        num_explanations);
}

}  // namespace taaco
