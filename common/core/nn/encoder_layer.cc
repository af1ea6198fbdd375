#include "common/core/nn/encoder_layer.h"

namespace taaco::nn {

template <typename T>
void EncoderLayer<T>::Init(const std::string& name, int width, int heads,
                           int ff_width, Rng& rng) {
  attention_.Init(name + ".self_attn", width, heads, rng);
  norm1_.Init(name + ".norm1", width);
  norm2_.Init(name + ".norm2", width);
  ff1_.Init(name + ".linear1", width, ff_width, rng);
  ff2_.Init(name + ".linear2", ff_width, width, rng);
}

template <typename T>
void EncoderLayer<T>::CollectParams(std::vector<Param<T>*>& out) {
  attention_.CollectParams(out);
  norm1_.CollectParams(out);
  norm2_.CollectParams(out);
  ff1_.CollectParams(out);
  ff2_.CollectParams(out);
}

template <typename T>
void EncoderLayer<T>::Forward(const Matrix<T>& x, const SequenceLayout& layout,
                              QueryRows query_rows, double dropout, Rng* rng,
                              Matrix<T>& y, Cache& cache) const {
  cache.training = dropout > 0 && rng != nullptr;
  if (query_rows == QueryRows::kAll) {
    cache.xq = x;
  } else {
    cache.xq.resize(layout.num_samples(), x.cols());
    for (int s = 0; s < layout.num_samples(); ++s) {
      cache.xq.row(s) = x.row(layout.offsets[s]);
    }
  }
  attention_.Forward(x, cache.xq, layout, query_rows, cache.attention_out,
                     cache.attention);
  const Eigen::Index rows = cache.xq.rows();
  if (cache.training) {
    cache.dropout_attention =
        DropoutMask<T>(rows, cache.attention_out.cols(), dropout, *rng);
    cache.attention_out.array() *= cache.dropout_attention.array();
  }
  Matrix<T> residual1 = cache.xq + cache.attention_out;
  norm1_.Forward(residual1, cache.x1, cache.norm1);
  ff1_.Forward(cache.x1, cache.hidden_pre);
  cache.hidden = cache.hidden_pre.cwiseMax(T(0));
  if (cache.training) {
    cache.dropout_hidden =
        DropoutMask<T>(rows, cache.hidden.cols(), dropout, *rng);
    cache.hidden.array() *= cache.dropout_hidden.array();
  }
  ff2_.Forward(cache.hidden, cache.ff_out);
  if (cache.training) {
    cache.dropout_ff = DropoutMask<T>(rows, cache.ff_out.cols(), dropout, *rng);
    cache.ff_out.array() *= cache.dropout_ff.array();
  }
  Matrix<T> residual2 = cache.x1 + cache.ff_out;
  norm2_.Forward(residual2, y, cache.norm2);
}

template <typename T>
void EncoderLayer<T>::Backward(const Matrix<T>& x, const SequenceLayout& layout,
                               QueryRows query_rows, const Cache& cache,
                               const Matrix<T>& dy,
                               const std::vector<Matrix<T>>* attention_grad,
                               Matrix<T>& dx) {
  Matrix<T> dresidual2;
  norm2_.Backward(cache.norm2, dy, dresidual2);
  Matrix<T> dff_out = dresidual2;
  if (cache.training) dff_out.array() *= cache.dropout_ff.array();
  Matrix<T> dhidden;
  ff2_.Backward(cache.hidden, dff_out, &dhidden);
  if (cache.training) dhidden.array() *= cache.dropout_hidden.array();
  dhidden.array() *= (cache.hidden_pre.array() > T(0)).template cast<T>();
  Matrix<T> dx1;
  ff1_.Backward(cache.x1, dhidden, &dx1);
  dx1 += dresidual2;
  Matrix<T> dresidual1;
  norm1_.Backward(cache.norm1, dx1, dresidual1);
  Matrix<T> dattention_out = dresidual1;
  if (cache.training) dattention_out.array() *= cache.dropout_attention.array();
  Matrix<T> dxq;
  attention_.Backward(x, cache.xq, layout, query_rows, cache.attention,
                      dattention_out, attention_grad, dx, dxq);
  dxq += dresidual1;
  if (query_rows == QueryRows::kAll) {
    dx += dxq;
  } else {
    for (int s = 0; s < layout.num_samples(); ++s) {
      dx.row(layout.offsets[s]) += dxq.row(s);
    }
  }
}

template class EncoderLayer<float>;
template class EncoderLayer<double>;

}  // namespace taaco::nn
