#include "common/core/multi_head_attention.h"

#include <cmath>

namespace taaco::nn {

template <typename T>
void MultiHeadAttention<T>::Init(const std::string& name, int width, int heads,
                                 Rng& rng) {
  width_ = width;
  heads_ = heads;
  query_.InitXavier(name + ".q", width, width, rng);
  key_.InitXavier(name + ".k", width, width, rng);
  value_.InitXavier(name + ".v", width, width, rng);
  output_.Init(name + ".out", width, width, rng);
  output_.bias().value.setZero();
}

template <typename T>
void MultiHeadAttention<T>::CollectParams(std::vector<Param<T>*>& out) {
  query_.CollectParams(out);
  key_.CollectParams(out);
  value_.CollectParams(out);
  output_.CollectParams(out);
}

template <typename T>
std::pair<int, int> MultiHeadAttention<T>::QueryBlock(
    const SequenceLayout& layout, QueryRows query_rows, int s) {
  if (query_rows == QueryRows::kOutOnly) return {s, 1};
  return {layout.offsets[s], layout.Span(s)};
}

template <typename T>
void MultiHeadAttention<T>::Forward(const Matrix<T>& x, const Matrix<T>& xq,
                                    const SequenceLayout& layout,
                                    QueryRows query_rows, Matrix<T>& y,
                                    Cache& cache) const {
  query_.Forward(xq, cache.q);
  key_.Forward(x, cache.k);
  value_.Forward(x, cache.v);
  const int head_width = width_ / heads_;
  const T scale = static_cast<T>(1.0 / std::sqrt(double(head_width)));
  cache.context.setZero(xq.rows(), width_);
  cache.attention.resize(layout.num_samples() * heads_);
  for (int s = 0; s < layout.num_samples(); ++s) {
    const auto [q_begin, q_count] = QueryBlock(layout, query_rows, s);
    const int k_begin = layout.offsets[s];
    const int length = layout.lengths[s];
    for (int h = 0; h < heads_; ++h) {
      const int col = h * head_width;
      Matrix<T>& a = cache.attention[s * heads_ + h];
      a.noalias() = scale * cache.q.block(q_begin, col, q_count, head_width) *
                    cache.k.block(k_begin, col, length, head_width).transpose();
      // Row softmax, shifted by the row max for stability.
      for (int r = 0; r < q_count; ++r) {
        const T max_value = a.row(r).maxCoeff();
        a.row(r) = (a.row(r).array() - max_value).exp();
        a.row(r) /= a.row(r).sum();
      }
      cache.context.block(q_begin, col, q_count, head_width).noalias() =
          a * cache.v.block(k_begin, col, length, head_width);
    }
  }
  output_.Forward(cache.context, y);
}

template <typename T>
void MultiHeadAttention<T>::Backward(
    const Matrix<T>& x, const Matrix<T>& xq, const SequenceLayout& layout,
    QueryRows query_rows, const Cache& cache, const Matrix<T>& dy,
    const std::vector<Matrix<T>>* attention_grad, Matrix<T>& dx,
    Matrix<T>& dxq) {
  Matrix<T> dcontext;
  output_.Backward(cache.context, dy, &dcontext);
  const int head_width = width_ / heads_;
  const T scale = static_cast<T>(1.0 / std::sqrt(double(head_width)));
  Matrix<T> dq = Matrix<T>::Zero(cache.q.rows(), width_);
  Matrix<T> dk = Matrix<T>::Zero(cache.k.rows(), width_);
  Matrix<T> dv = Matrix<T>::Zero(cache.v.rows(), width_);
  Matrix<T> da;
  for (int s = 0; s < layout.num_samples(); ++s) {
    const auto [q_begin, q_count] = QueryBlock(layout, query_rows, s);
    const int k_begin = layout.offsets[s];
    const int length = layout.lengths[s];
    for (int h = 0; h < heads_; ++h) {
      const int col = h * head_width;
      const Matrix<T>& a = cache.attention[s * heads_ + h];
      const auto dcontext_block =
          dcontext.block(q_begin, col, q_count, head_width);
      dv.block(k_begin, col, length, head_width).noalias() +=
          a.transpose() * dcontext_block;
      da.noalias() =
          dcontext_block *
          cache.v.block(k_begin, col, length, head_width).transpose();
      if (attention_grad != nullptr) da.row(0) += (*attention_grad)[s].row(h);
      // Softmax backward: ds = a * (da - sum(da * a)).
      for (int r = 0; r < q_count; ++r) {
        const T dot = (da.row(r).array() * a.row(r).array()).sum();
        da.row(r) = (a.row(r).array() * (da.row(r).array() - dot)).matrix();
      }
      da *= scale;
      dq.block(q_begin, col, q_count, head_width).noalias() +=
          da * cache.k.block(k_begin, col, length, head_width);
      dk.block(k_begin, col, length, head_width).noalias() +=
          da.transpose() * cache.q.block(q_begin, col, q_count, head_width);
    }
  }
  Matrix<T> dx_from_v;
  query_.Backward(xq, dq, &dxq);
  key_.Backward(x, dk, &dx);
  value_.Backward(x, dv, &dx_from_v);
  dx += dx_from_v;
}

template class MultiHeadAttention<float>;
template class MultiHeadAttention<double>;

}  // namespace taaco::nn
