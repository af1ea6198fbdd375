#ifndef TAACO_COMMON_CORE_NN_TOKEN_EMBEDDING_H_
#define TAACO_COMMON_CORE_NN_TOKEN_EMBEDDING_H_

#include <string>
#include <vector>

#include "common/core/nn/linear.h"
#include "common/core/nn/network_batch.h"
#include "common/core/nn/nn_tensor.h"

namespace taaco::nn {

// Turns token specs into width-96 vectors:
//   concept token: [ |type_emb(type)| | |proj(lang_emb(concept))| | |mlp(m)| ]
//   state token:   [ |type_emb(state)| | |state_emb(var)| | |mlp(value)| ]
//   <OUT>:         a learned vector
// where |.| is L2 normalization and mlp is 1 -> 16 -> ReLU -> part width.
template <typename T>
class TokenEmbedding {
 public:
  struct Cache {
    Matrix<T> type_norm;
    Eigen::Matrix<T, Eigen::Dynamic, 1> type_norms;
    Matrix<T> projected;  // text projection before normalization
    Matrix<T> projected_norm;
    Eigen::Matrix<T, Eigen::Dynamic, 1> projected_norms;
    Matrix<T> state_norm;
    Eigen::Matrix<T, Eigen::Dynamic, 1> state_norms;
    std::vector<int> scored_rows;  // rows with a score part
    Matrix<T> score_in, score_hidden_pre, score_hidden, score_out, score_norm;
    Eigen::Matrix<T, Eigen::Dynamic, 1> score_norms;
  };

  void Init(int text_dim, int num_states, int part_width, Rng& rng);

  void Forward(const NetworkBatch<T>& batch, Matrix<T>& x, Cache& cache) const;
  // The normalized projection of text embeddings, as Forward computes it;
  // for NetworkBatch::projected_texts.
  void ProjectTexts(const Matrix<T>& texts, Matrix<T>& out) const;
  void Backward(const NetworkBatch<T>& batch, const Cache& cache,
                const Matrix<T>& dx);

  int width() const { return 3 * part_width_; }
  int num_states() const {
    return static_cast<int>(state_embedding_.value.rows());
  }
  void CollectParams(std::vector<Param<T>*>& out);

  // Read access for the packed inference copy.
  const Param<T>& type_embedding() const { return type_embedding_; }
  const Linear<T>& text_projection() const { return text_projection_; }
  const Param<T>& state_embedding() const { return state_embedding_; }
  const Linear<T>& score_hidden() const { return score_hidden_; }
  const Linear<T>& score_output() const { return score_output_; }
  const Param<T>& out_token() const { return out_token_; }

 private:
  int part_width_ = 32;
  Param<T> type_embedding_;    // kNumTypeSlots x part
  Linear<T> text_projection_;  // text_dim -> part
  Param<T> state_embedding_;   // num_states x part
  Linear<T> score_hidden_;     // 1 -> 16
  Linear<T> score_output_;     // 16 -> part
  Param<T> out_token_;         // 1 x width
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_TOKEN_EMBEDDING_H_
