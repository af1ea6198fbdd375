#ifndef TAACO_COMMON_CORE_NN_NETWORK_BATCH_H_
#define TAACO_COMMON_CORE_NN_NETWORK_BATCH_H_

#include <cstdint>
#include <vector>

#include "common/core/nn/nn_tensor.h"
#include "common/core/nn/sequence_layout.h"

namespace taaco::nn {

enum class TokenKind : uint8_t { kOut, kConcept, kState, kPadding };

// The slot of the type embedding that state-variable tokens use; slots
// 0-3 are the component types.
inline constexpr int kStateTypeSlot = 4;
inline constexpr int kNumTypeSlots = 5;

// One input token before embedding.
struct TokenSpec {
  TokenKind kind = TokenKind::kPadding;
  int type_slot = 0;    // component type 0-3, or kStateTypeSlot
  int text_row = 0;     // kConcept: row of the batch's text embeddings
  int state_index = 0;  // kState: which state variable
  float value = 0;      // kConcept: score in [0,1]; kState: -1, 0 or 1
};

// A batch ready for the network: tokens laid out per SequenceLayout (row
// offsets[s] is sample s's <OUT> token), the language embeddings that
// concept tokens refer to, and the training targets.
template <typename T>
struct NetworkBatch {
  std::vector<TokenSpec> tokens;
  SequenceLayout layout;
  const Matrix<T>* text_embeddings = nullptr;
  // Inference only: the text parts already projected and normalized (one
  // row per text embedding row), so a Predict skips that projection.
  const Matrix<T>* projected_texts = nullptr;
  // Per sample: the class index, or -1 when not training.
  std::vector<int> labels;
  // Per sample: token positions (relative to its offset) that the person
  // named as explanations; the explanation loss applies only to samples with
  // has_explanation set.
  std::vector<std::vector<int>> explanation_positions;
  std::vector<uint8_t> has_explanation;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_NETWORK_BATCH_H_
