#ifndef TAACO_COMMON_CORE_NN_INFERENCE_NETWORK_H_
#define TAACO_COMMON_CORE_NN_INFERENCE_NETWORK_H_

#include <array>
#include <vector>

#include "common/core/kernels/kernels.h"
#include "common/core/kernels/packed_weights.h"
#include "common/core/nn/taaco_network.h"

namespace taaco::nn {

// A trained TaacoNetwork<float> (token embedding, encoder stack, head)
// repacked for answering one sample at a time at one kernel level: weights
// in that level's format (see kernels::PackedWeights: half floats where the
// CPU converts them, on AMX tiles where it has them), products that
// allocate nothing once their per-thread scratch has grown.
// It computes what TaacoNetwork::Forward computes for one sample without
// dropout, up to the rounding of the weights (the tests bound the
// difference).
//
// Two rewrites make it cheaper than the layers it copies, with the same
// result in exact arithmetic:
//  - The first layer's query/key/value of a token is the sum of what its
//    three parts contribute. The type and middle (concept text or state
//    variable) parts come from small fixed sets, so their contributions are
//    computed here once; per call only the score part's is, once per
//    distinct score.
//  - The last layer only needs <OUT>'s row, so its attention is taken over
//    the input rows themselves: <OUT>'s query is folded into the key weights
//    (a bias term common to every key cancels in the softmax), and the
//    value weights are applied once to the attention-weighted input (the
//    weights sum to 1, so the value bias passes through). No key or value
//    row is computed for any token.
class InferenceNetwork {
 public:
  // Copies what it needs; `network` and `projected_concepts` may change or go
  // away afterwards. `projected_concepts` (TokenEmbedding::ProjectTexts of the
  // model's concept texts) are the rows that concept tokens' text rows index
  // in the Forward without texts; null if every sample brings its own.
  // `kernels` must outlive the network.
  InferenceNetwork(const TaacoNetwork<float>& network,
                   const Matrix<float>* projected_concepts,
                   const kernels::Kernels& kernels = kernels::ActiveKernels());

  struct Output {
    std::array<float, 4> logits{};
    // Final-layer attention from <OUT> to each token, averaged over heads.
    std::vector<float> out_attention;
  };
  // One sample's tokens (<OUT> first), whose concept tokens index the
  // projected concepts given at construction. Thread-safe.
  void Forward(const std::vector<TokenSpec>& tokens, Output& output) const;
  // The same with the sample's own texts: concept tokens' text rows index
  // `projected_texts` (TokenEmbedding::ProjectTexts of the texts).
  void Forward(const std::vector<TokenSpec>& tokens,
               const Matrix<float>& projected_texts, Output& output) const;

 private:
  using PackedWeights = kernels::PackedWeights;
  struct Layer {
    // Empty in the first layer (see FirstProjection) and, for key_value, in
    // the last one.
    PackedWeights query, key_value;
    PackedWeights output, ff1, ff2;
    std::vector<float> query_bias, key_value_bias, output_bias, ff1_bias,
        ff2_bias;
    std::vector<float> norm1_gain, norm1_bias, norm2_gain, norm2_bias;
    // Last layer only, per head h: the transposed key rows of h (so that
    // <OUT>'s query times them gives the vector its scores are taken with),
    // and the value rows of h with their bias.
    std::vector<PackedWeights> head_keys, head_values;
    std::vector<float> value_bias;
  };
  // The first layer's [query | key | value] rows, by token part.
  struct FirstProjection {
    Matrix<float> type_rows;     // per type slot, with the biases added
    Matrix<float> state_rows;    // per state variable (middle part)
    Matrix<float> concept_rows;  // per projected concept text (middle part)
    std::vector<float> out_row;  // the <OUT> token's whole row
    PackedWeights middle;        // for texts given per call
    PackedWeights score;
  };
  struct Scratch;

  // Writes the first layer's input rows, as TokenEmbedding::Forward does, and
  // each token's index into the distinct scores whose rows it writes to
  // `scratch.score_parts`.
  void Embed(const std::vector<TokenSpec>& tokens, const float* middle_texts,
             float* x, Scratch& scratch) const;
  // The first layer's query and key/value rows from the precomputed parts;
  // `text_rows` holds the middle contributions of the texts tokens index.
  void FirstLayerProjections(const std::vector<TokenSpec>& tokens,
                             const Matrix<float>& text_rows,
                             Scratch& scratch) const;
  void Run(const std::vector<TokenSpec>& tokens, const float* middle_texts,
           const Matrix<float>& text_rows, Output& output) const;

  // Self-attention of all n rows with the query and key/value rows in
  // `scratch`; writes the context rows.
  void AttendAll(int n, Scratch& scratch) const;
  // The last layer's attention for <OUT> only, from the input rows `x`;
  // writes <OUT>'s context row and its attention to each token.
  void AttendFromOut(const Layer& layer, int n, const float* x,
                     Scratch& scratch, float* out_attention) const;
  // Output projection, residual, norm and feed-forward for `rows` rows.
  void FinishLayer(const Layer& layer, int rows, const float* x, float* y,
                   Scratch& scratch) const;

  // A (rows x cols) row-major weight packed at this network's level.
  PackedWeights Pack(
      const Matrix<float>& weight,
      PackedWeights::Use use = PackedWeights::Use::kOneRow) const;

  const kernels::Kernels* kernels_;
  int width_ = 0;
  int part_ = 0;  // a third of the width
  int heads_ = 0;
  // Token embedding, normalized where TokenEmbedding normalizes per call.
  Matrix<float> type_parts_, state_parts_;
  Matrix<float> concept_parts_;  // the projected concepts, if given
  std::vector<float> out_token_;
  std::vector<float> score_hidden_weight_, score_hidden_bias_;  // 1 -> 16
  Matrix<float> score_output_transposed_;                       // 16 x part
  std::vector<float> score_output_bias_;
  FirstProjection first_;
  std::vector<Layer> layers_;
  PackedWeights head_hidden_, head_output_;
  std::vector<float> head_hidden_bias_, head_output_bias_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_INFERENCE_NETWORK_H_
