#ifndef TAACO_COMMON_CORE_MODEL_SAMPLE_BATCH_H_
#define TAACO_COMMON_CORE_MODEL_SAMPLE_BATCH_H_

#include <vector>

#include "common/core/model/model_featurizer.h"
#include "common/core/nn/network_batch.h"
#include "common/core/nn/nn_tensor.h"

namespace taaco {

// Featurized samples as one batch of the float network. `pad_to` > 0 pads
// every sample to that many rows. Concept tokens index `concept_texts`
// (text_dim wide); in the no-concepts ablation, samples bring their own
// texts, combined into `text_storage`. Labels are -1 and explanations
// empty: training fills them in.
nn::NetworkBatch<float> MakeSampleBatch(
    const std::vector<const ModelSample*>& samples, int pad_to,
    bool use_concepts, int text_dim, const nn::Matrix<float>& concept_texts,
    nn::Matrix<float>& text_storage);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_SAMPLE_BATCH_H_
