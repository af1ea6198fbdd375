#ifndef TAACO_COMMON_CORE_NN_TAACO_NETWORK_H_
#define TAACO_COMMON_CORE_NN_TAACO_NETWORK_H_

#include <vector>

#include "common/core/nn/encoder_layer.h"
#include "common/core/nn/linear.h"
#include "common/core/nn/network_batch.h"
#include "common/core/nn/nn_tensor.h"
#include "common/core/nn/token_embedding.h"

namespace taaco::nn {

struct NetworkShape {
  int text_dim = 256;  // language-embedding width
  int num_states = 8;
  int part_width = 32;  // each third of a token; model width is 3x
  int heads = 2;
  int layers = 2;
  int ff_width = 256;
};

// Loss of one batch, averaged over its samples.
struct LossBreakdown {
  double total = 0;
  double classification = 0;  // cross-entropy
  double explanation = 0;     // BCE on explanation probabilities, unweighted
  int correct = 0;            // samples whose argmax equals the label
};

// The TAACo network: token embedding, a stack of post-norm encoder layers
// (the last computing only <OUT>), and an MLP head over <OUT>.
template <typename T>
class TaacoNetwork {
 public:
  struct Output {
    Matrix<T> logits;  // samples x 4
    // Per sample: final-layer attention from <OUT> to each of its valid
    // tokens (position 0 is <OUT> itself), averaged over heads.
    std::vector<RowVector<T>> out_attention;
  };

  void Init(const NetworkShape& shape, Rng& rng);

  // Inference or training forward pass. Dropout applies when `dropout_rng`
  // is non-null and rate > 0.
  // Thread-safe: concurrent calls on one network are fine.
  void Forward(const NetworkBatch<T>& batch, double dropout, Rng* dropout_rng,
               Output& output) const;

  // See TokenEmbedding::ProjectTexts.
  void ProjectTexts(const Matrix<T>& texts, Matrix<T>& out) const {
    embedding_.ProjectTexts(texts, out);
  }

  // Forward, loss and backward on a labelled batch: gradients are added to
  // the parameters' grad. `explanation_weight` is the lambda of the
  // explanation BCE term.
  LossBreakdown ForwardBackward(const NetworkBatch<T>& batch,
                                double explanation_weight, double dropout,
                                Rng* dropout_rng);

  // Loss only (no gradients): for finite-difference checks.
  LossBreakdown Loss(const NetworkBatch<T>& batch, double explanation_weight);

  std::vector<Param<T>*> Params();
  std::vector<const Param<T>*> Params() const;
  const NetworkShape& shape() const { return shape_; }
  const TokenEmbedding<T>& embedding() const { return embedding_; }
  const std::vector<EncoderLayer<T>>& layers() const { return layers_; }
  const Linear<T>& head_hidden() const { return head_hidden_; }
  const Linear<T>& head_output() const { return head_output_; }
  int64_t NumParameters();

 private:
  struct Cache {
    typename TokenEmbedding<T>::Cache embedding;
    std::vector<Matrix<T>> layer_inputs;  // input of each layer
    std::vector<typename EncoderLayer<T>::Cache> layers;
    Matrix<T> final_out;  // last layer output (one row per sample)
    Matrix<T> head_hidden_pre, head_hidden;
  };

  void ForwardInternal(const NetworkBatch<T>& batch, double dropout,
                       Rng* dropout_rng, Output& output, Cache& cache) const;
  LossBreakdown ComputeLoss(const NetworkBatch<T>& batch, const Output& output,
                            double explanation_weight, Matrix<T>* dlogits,
                            std::vector<Matrix<T>>* attention_grad) const;

  NetworkShape shape_;
  TokenEmbedding<T> embedding_;
  std::vector<EncoderLayer<T>> layers_;
  Linear<T> head_hidden_;
  Linear<T> head_output_;
  Cache cache_;  // reused by the (single-threaded) training passes
};

// p = 1 - exp(-w): the explanation probability of an attention weight.
template <typename T>
T ExplanationProbability(T attention) {
  return T(1) - std::exp(-attention);
}

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_TAACO_NETWORK_H_
