#include "common/core/nn/token_embedding.h"

#include "common/core/nn/row_l2_normalize.h"

namespace taaco::nn {

template <typename T>
void TokenEmbedding<T>::Init(int text_dim, int num_states, int part_width,
                             Rng& rng) {
  part_width_ = part_width;
  type_embedding_.name = "embedding.type";
  type_embedding_.Resize(kNumTypeSlots, part_width);
  type_embedding_.InitNormal(T(1), rng);
  text_projection_.Init("embedding.concept_projector", text_dim, part_width,
                        rng);
  state_embedding_.name = "embedding.state";
  state_embedding_.Resize(std::max(num_states, 1), part_width);
  state_embedding_.InitNormal(T(1), rng);
  score_hidden_.Init("embedding.score_projector.0", 1, 16, rng);
  score_output_.Init("embedding.score_projector.2", 16, part_width, rng);
  out_token_.name = "embedding.out_token";
  out_token_.Resize(1, 3 * part_width);
  out_token_.InitNormal(T(1) / std::sqrt(T(3 * part_width)), rng);
}

template <typename T>
void TokenEmbedding<T>::CollectParams(std::vector<Param<T>*>& out) {
  out.push_back(&type_embedding_);
  text_projection_.CollectParams(out);
  out.push_back(&state_embedding_);
  score_hidden_.CollectParams(out);
  score_output_.CollectParams(out);
  out.push_back(&out_token_);
}

template <typename T>
void TokenEmbedding<T>::Forward(const NetworkBatch<T>& batch, Matrix<T>& x,
                                Cache& cache) const {
  const int p = part_width_;
  RowL2NormalizeForward<T>(type_embedding_.value, cache.type_norm,
                           cache.type_norms);
  const bool precomputed = batch.projected_texts != nullptr;
  const bool has_text = !precomputed && batch.text_embeddings != nullptr &&
                        batch.text_embeddings->rows() > 0;
  if (has_text) {
    text_projection_.Forward(*batch.text_embeddings, cache.projected);
    RowL2NormalizeForward<T>(cache.projected, cache.projected_norm,
                             cache.projected_norms);
  }
  RowL2NormalizeForward<T>(state_embedding_.value, cache.state_norm,
                           cache.state_norms);
  const int rows = static_cast<int>(batch.tokens.size());
  cache.scored_rows.clear();
  for (int r = 0; r < rows; ++r) {
    const TokenKind kind = batch.tokens[r].kind;
    if (kind == TokenKind::kConcept || kind == TokenKind::kState) {
      cache.scored_rows.push_back(r);
    }
  }
  const int scored = static_cast<int>(cache.scored_rows.size());
  cache.score_in.resize(scored, 1);
  for (int i = 0; i < scored; ++i) {
    cache.score_in(i, 0) =
        static_cast<T>(batch.tokens[cache.scored_rows[i]].value);
  }
  score_hidden_.Forward(cache.score_in, cache.score_hidden_pre);
  cache.score_hidden = cache.score_hidden_pre.cwiseMax(T(0));
  score_output_.Forward(cache.score_hidden, cache.score_out);
  RowL2NormalizeForward<T>(cache.score_out, cache.score_norm,
                           cache.score_norms);

  const Matrix<T>& text_parts =
      precomputed ? *batch.projected_texts : cache.projected_norm;
  x.setZero(rows, 3 * p);
  for (int r = 0; r < rows; ++r) {
    const TokenSpec& token = batch.tokens[r];
    switch (token.kind) {
      case TokenKind::kOut:
        x.row(r) = out_token_.value.row(0);
        break;
      case TokenKind::kConcept:
        x.row(r).segment(0, p) = cache.type_norm.row(token.type_slot);
        x.row(r).segment(p, p) = text_parts.row(token.text_row);
        break;
      case TokenKind::kState:
        x.row(r).segment(0, p) = cache.type_norm.row(kStateTypeSlot);
        x.row(r).segment(p, p) = cache.state_norm.row(token.state_index);
        break;
      case TokenKind::kPadding:
        break;
    }
  }
  for (int i = 0; i < scored; ++i) {
    x.row(cache.scored_rows[i]).segment(2 * p, p) = cache.score_norm.row(i);
  }
}

template <typename T>
void TokenEmbedding<T>::ProjectTexts(const Matrix<T>& texts,
                                     Matrix<T>& out) const {
  Matrix<T> projected;
  Eigen::Matrix<T, Eigen::Dynamic, 1> norms;
  text_projection_.Forward(texts, projected);
  RowL2NormalizeForward<T>(projected, out, norms);
}

template <typename T>
void TokenEmbedding<T>::Backward(const NetworkBatch<T>& batch,
                                 const Cache& cache, const Matrix<T>& dx) {
  const int p = part_width_;
  Matrix<T> dtype = Matrix<T>::Zero(cache.type_norm.rows(), p);
  Matrix<T> dprojected = Matrix<T>::Zero(cache.projected_norm.rows(), p);
  Matrix<T> dstate = Matrix<T>::Zero(cache.state_norm.rows(), p);
  const int rows = static_cast<int>(batch.tokens.size());
  for (int r = 0; r < rows; ++r) {
    const TokenSpec& token = batch.tokens[r];
    switch (token.kind) {
      case TokenKind::kOut:
        out_token_.grad.row(0) += dx.row(r);
        break;
      case TokenKind::kConcept:
        dtype.row(token.type_slot) += dx.row(r).segment(0, p);
        dprojected.row(token.text_row) += dx.row(r).segment(p, p);
        break;
      case TokenKind::kState:
        dtype.row(kStateTypeSlot) += dx.row(r).segment(0, p);
        dstate.row(token.state_index) += dx.row(r).segment(p, p);
        break;
      case TokenKind::kPadding:
        break;
    }
  }
  Matrix<T> dpre;
  RowL2NormalizeBackward<T>(cache.type_norm, cache.type_norms, dtype, dpre);
  type_embedding_.grad += dpre;
  RowL2NormalizeBackward<T>(cache.state_norm, cache.state_norms, dstate, dpre);
  state_embedding_.grad += dpre;
  if (cache.projected_norm.rows() > 0) {
    RowL2NormalizeBackward<T>(cache.projected_norm, cache.projected_norms,
                              dprojected, dpre);
    text_projection_.Backward(*batch.text_embeddings, dpre, nullptr);
  }
  const int scored = static_cast<int>(cache.scored_rows.size());
  if (scored == 0) return;
  Matrix<T> dscore_norm(scored, p);
  for (int i = 0; i < scored; ++i) {
    dscore_norm.row(i) = dx.row(cache.scored_rows[i]).segment(2 * p, p);
  }
  Matrix<T> dscore_out;
  RowL2NormalizeBackward<T>(cache.score_norm, cache.score_norms, dscore_norm,
                            dscore_out);
  Matrix<T> dhidden;
  score_output_.Backward(cache.score_hidden, dscore_out, &dhidden);
  dhidden.array() *= (cache.score_hidden_pre.array() > T(0)).template cast<T>();
  score_hidden_.Backward(cache.score_in, dhidden, nullptr);
}

template class TokenEmbedding<float>;
template class TokenEmbedding<double>;

}  // namespace taaco::nn
