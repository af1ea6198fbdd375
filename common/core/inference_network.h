#ifndef TAACO_COMMON_CORE_INFERENCE_NETWORK_H_
#define TAACO_COMMON_CORE_INFERENCE_NETWORK_H_

#include <array>
#include <vector>

#include "common/core/small_gemm.h"
#include "common/core/taaco_network.h"

namespace taaco::nn {

// A trained TaacoNetwork<float> (token embedding, encoder stack, head)
// repacked for answering one sample at a time: half-float encoder and head
// weights (see HalfWeights), products without packing or allocation,
// per-thread scratch space. It computes what TaacoNetwork::Forward computes
// for one sample without dropout, up to the rounding of the weights (the
// tests bound the difference).
class InferenceNetwork {
 public:
  // Copies what it needs; `network` may change or go away afterwards.
  explicit InferenceNetwork(const TaacoNetwork<float>& network);

  struct Output {
    std::array<float, 4> logits{};
    // Final-layer attention from <OUT> to each token, averaged over heads.
    std::vector<float> out_attention;
  };
  // One sample's tokens (<OUT> first); concept tokens' text rows index
  // `projected_texts` (TokenEmbedding::ProjectTexts of the texts).
  // Thread-safe.
  void Forward(const std::vector<TokenSpec>& tokens,
               const Matrix<float>& projected_texts, Output& output) const;

 private:
  struct Layer {
    HalfWeights query, key_value, output, ff1, ff2;
    std::vector<float> query_bias, key_value_bias, output_bias, ff1_bias,
        ff2_bias;
    std::vector<float> norm1_gain, norm1_bias, norm2_gain, norm2_bias;
  };
  struct Scratch;

  // Writes the first layer's input rows, as TokenEmbedding::Forward does.
  void Embed(const std::vector<TokenSpec>& tokens,
             const Matrix<float>& projected_texts, float* x) const;

  // One layer over all n rows of `x` (all rows query) or, for the last
  // layer, only row 0; writes the output rows to `y`.
  void RunLayer(const Layer& layer, int n, bool out_only, const float* x,
                float* y, Scratch& scratch, float* out_attention) const;

  int width_ = 0;
  int part_ = 0;  // a third of the width
  int heads_ = 0;
  // Token embedding, normalized where TokenEmbedding normalizes per call.
  Matrix<float> type_parts_, state_parts_;
  std::vector<float> out_token_;
  std::vector<float> score_hidden_weight_, score_hidden_bias_;  // 1 -> 16
  Matrix<float> score_output_transposed_;                       // 16 x part
  std::vector<float> score_output_bias_;
  std::vector<Layer> layers_;
  HalfWeights head_hidden_, head_output_;
  std::vector<float> head_hidden_bias_, head_output_bias_;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_INFERENCE_NETWORK_H_
