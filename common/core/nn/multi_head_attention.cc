#include "common/core/nn/multi_head_attention.h"

#include <cmath>

#include "common/core/nn/matrix_product.h"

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
  const int d = width_;
  const int head_width = d / heads_;
  const T scale = static_cast<T>(1.0 / std::sqrt(double(head_width)));
  cache.context.setZero(xq.rows(), d);
  cache.attention.resize(layout.num_samples() * heads_);
  // Row-major blocks: row r, column c of a d-wide matrix is at r * d + c.
  auto at = [d](const Matrix<T>& m, int row, int col) {
    return m.data() + static_cast<size_t>(row) * d + col;
  };
  for (int s = 0; s < layout.num_samples(); ++s) {
    const auto [q_begin, q_count] = QueryBlock(layout, query_rows, s);
    const int k_begin = layout.offsets[s];
    const int length = layout.lengths[s];
    for (int h = 0; h < heads_; ++h) {
      const int col = h * head_width;
      Matrix<T>& a = cache.attention[s * heads_ + h];
      a.resize(q_count, length);
      MatrixProduct<T>(false, true, q_count, length, head_width, scale,
                       at(cache.q, q_begin, col), d, at(cache.k, k_begin, col),
                       d, T(0), a.data(), length);
      SoftmaxRows<T>(q_count, length, length, a.data());
      MatrixProduct<T>(
          false, false, q_count, head_width, length, T(1), a.data(), length,
          at(cache.v, k_begin, col), d, T(0),
          cache.context.data() + static_cast<size_t>(q_begin) * d + col, d);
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
  const int d = width_;
  const int head_width = d / heads_;
  const T scale = static_cast<T>(1.0 / std::sqrt(double(head_width)));
  Matrix<T> dq = Matrix<T>::Zero(cache.q.rows(), d);
  Matrix<T> dk = Matrix<T>::Zero(cache.k.rows(), d);
  Matrix<T> dv = Matrix<T>::Zero(cache.v.rows(), d);
  Matrix<T> da;
  // Row-major blocks: row r, column c of a d-wide matrix is at r * d + c.
  auto at = [d](auto& m, int row, int col) {
    return m.data() + static_cast<size_t>(row) * d + col;
  };
  for (int s = 0; s < layout.num_samples(); ++s) {
    const auto [q_begin, q_count] = QueryBlock(layout, query_rows, s);
    const int k_begin = layout.offsets[s];
    const int length = layout.lengths[s];
    for (int h = 0; h < heads_; ++h) {
      const int col = h * head_width;
      const Matrix<T>& a = cache.attention[s * heads_ + h];
      const T* dcontext_block = at(dcontext, q_begin, col);
      MatrixProduct<T>(true, false, length, head_width, q_count, T(1), a.data(),
                       length, dcontext_block, d, T(1), at(dv, k_begin, col),
                       d);
      da.resize(q_count, length);
      MatrixProduct<T>(false, true, q_count, length, head_width, T(1),
                       dcontext_block, d, at(cache.v, k_begin, col), d, T(0),
                       da.data(), length);
      if (attention_grad != nullptr) da.row(0) += (*attention_grad)[s].row(h);
      // Softmax backward: ds = a * (da - sum(da * a)).
      for (int r = 0; r < q_count; ++r) {
        const T dot = (da.row(r).array() * a.row(r).array()).sum();
        da.row(r) = (a.row(r).array() * (da.row(r).array() - dot)).matrix();
      }
      da *= scale;
      MatrixProduct<T>(false, false, q_count, head_width, length, T(1),
                       da.data(), length, at(cache.k, k_begin, col), d, T(1),
                       at(dq, q_begin, col), d);
      MatrixProduct<T>(true, false, length, head_width, q_count, T(1),
                       da.data(), length, at(cache.q, q_begin, col), d, T(1),
                       at(dk, k_begin, col), d);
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
