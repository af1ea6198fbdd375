#ifndef TAACO_COMMON_CORE_MODEL_MODEL_SNAPSHOT_H_
#define TAACO_COMMON_CORE_MODEL_MODEL_SNAPSHOT_H_

#include <string>

#include "absl/status/statusor.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_config.h"
#include "common/core/nn/nn_tensor.h"
#include "common/core/nn/taaco_network.h"
#include "common/core/text/text_embedder.h"

namespace taaco {

// Everything a trained model is: what a model blob holds, what the trainer
// produces and what a served model is built from.
struct ModelSnapshot {
  // Decoded from a blob: the fields that shape the stored model
  // (ModelConfig::StoredModelString); training fields at their defaults.
  ModelConfig config;
  Vocabulary vocabulary;
  std::string embedder_name;
  // One language embedding per vocabulary concept, in
  // ConceptTokenTexts() order.
  nn::Matrix<float> concept_texts;
  nn::TaacoNetwork<float> network;
};

// The network's shape for a configuration, vocabulary and embedding width.
nn::NetworkShape ModelNetworkShape(const ModelConfig& config,
                                   const Vocabulary& vocabulary, int text_dim);

// FAILED_PRECONDITION unless `embedder` is the one the snapshot's concept
// texts were embedded with (a null embedder is never checked).
absl::Status CheckSameEmbedder(const ModelSnapshot& snapshot,
                               const TextEmbedder* embedder);

// Versioned, checksummed bytes (see model_blob.h); decoding gives back the
// same floats, so predictions are bit-identical.
std::string EncodeModelSnapshot(const ModelSnapshot& snapshot);
// The network comes without gradient buffers (a model to serve needs
// none). DATA_LOSS for corrupt or inconsistent bytes.
absl::StatusOr<ModelSnapshot> DecodeModelSnapshot(const std::string& bytes);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_MODEL_SNAPSHOT_H_
