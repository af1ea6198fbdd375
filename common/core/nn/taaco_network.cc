#include "common/core/nn/taaco_network.h"

#include <algorithm>
#include <cmath>

namespace taaco::nn {

template <typename T>
void TaacoNetwork<T>::Init(const NetworkShape& shape, Rng& rng) {
  shape_ = shape;
  const int width = 3 * shape.part_width;
  embedding_.Init(shape.text_dim, shape.num_states, shape.part_width, rng);
  layers_.resize(shape.layers);
  for (int l = 0; l < shape.layers; ++l) {
    layers_[l].Init("encoder.layers." + std::to_string(l), width, shape.heads,
                    shape.ff_width, rng);
  }
  head_hidden_.Init("head.0", width, width, rng);
  head_output_.Init("head.2", width, 4, rng);
}

template <typename T>
std::vector<Param<T>*> TaacoNetwork<T>::Params() {
  std::vector<Param<T>*> out;
  embedding_.CollectParams(out);
  for (auto& layer : layers_) layer.CollectParams(out);
  head_hidden_.CollectParams(out);
  head_output_.CollectParams(out);
  return out;
}

template <typename T>
std::vector<const Param<T>*> TaacoNetwork<T>::Params() const {
  // Collecting only reads; the mutable overload hands out the same list.
  const std::vector<Param<T>*> mutable_params =
      const_cast<TaacoNetwork<T>*>(this)->Params();
  return std::vector<const Param<T>*>(mutable_params.begin(),
                                      mutable_params.end());
}

template <typename T>
int64_t TaacoNetwork<T>::NumParameters() {
  int64_t total = 0;
  for (Param<T>* param : Params()) total += param->value.size();
  return total;
}

template <typename T>
void TaacoNetwork<T>::ForwardInternal(const NetworkBatch<T>& batch,
                                      double dropout, Rng* dropout_rng,
                                      Output& output, Cache& cache) const {
  const int num_layers = static_cast<int>(layers_.size());
  cache.layer_inputs.resize(num_layers);
  cache.layers.resize(num_layers);
  embedding_.Forward(batch, cache.layer_inputs[0], cache.embedding);
  for (int l = 0; l < num_layers; ++l) {
    const bool last = l + 1 == num_layers;
    Matrix<T>& out = last ? cache.final_out : cache.layer_inputs[l + 1];
    layers_[l].Forward(cache.layer_inputs[l], batch.layout,
                       last ? QueryRows::kOutOnly : QueryRows::kAll, dropout,
                       dropout_rng, out, cache.layers[l]);
  }
  head_hidden_.Forward(cache.final_out, cache.head_hidden_pre);
  cache.head_hidden = cache.head_hidden_pre.cwiseMax(T(0));
  head_output_.Forward(cache.head_hidden, output.logits);

  const auto& attention = cache.layers.back().attention.attention;
  const int heads = shape_.heads;
  const int samples = batch.layout.num_samples();
  output.out_attention.resize(samples);
  for (int s = 0; s < samples; ++s) {
    RowVector<T>& averaged = output.out_attention[s];
    averaged = attention[s * heads].row(0);
    for (int h = 1; h < heads; ++h) averaged += attention[s * heads + h].row(0);
    averaged /= T(heads);
  }
}

template <typename T>
void TaacoNetwork<T>::Forward(const NetworkBatch<T>& batch, double dropout,
                              Rng* dropout_rng, Output& output) const {
  Cache cache;
  ForwardInternal(batch, dropout, dropout_rng, output, cache);
}

template <typename T>
LossBreakdown TaacoNetwork<T>::ComputeLoss(
    const NetworkBatch<T>& batch, const Output& output,
    double explanation_weight, Matrix<T>* dlogits,
    std::vector<Matrix<T>>* attention_grad) const {
  LossBreakdown loss;
  const int samples = batch.layout.num_samples();
  const T inv_samples = T(1) / T(samples);
  const T eps = T(1e-7);
  if (dlogits != nullptr) dlogits->setZero(samples, output.logits.cols());
  if (attention_grad != nullptr) attention_grad->resize(samples);
  for (int s = 0; s < samples; ++s) {
    const auto logits = output.logits.row(s);
    const T max_logit = logits.maxCoeff();
    const RowVector<T> exp_logits = (logits.array() - max_logit).exp().matrix();
    const T sum = exp_logits.sum();
    const int label = batch.labels[s];
    Eigen::Index argmax;
    logits.maxCoeff(&argmax);
    if (argmax == label) ++loss.correct;
    loss.classification -= double(logits(label) - max_logit - std::log(sum));
    if (dlogits != nullptr) {
      dlogits->row(s) = exp_logits / sum * inv_samples;
      (*dlogits)(s, label) -= inv_samples;
    }
    const int length = batch.layout.lengths[s];
    if (attention_grad != nullptr) {
      (*attention_grad)[s].setZero(shape_.heads, length);
    }
    if (!batch.has_explanation[s] || length < 2 || explanation_weight == 0) {
      continue;
    }
    // Targets over the sample's non-<OUT> tokens.
    std::vector<T> target(length, T(0));
    for (int position : batch.explanation_positions[s]) target[position] = 1;
    const T inv_tokens = T(1) / T(length - 1);
    double sample_bce = 0;
    for (int i = 1; i < length; ++i) {
      const T w = output.out_attention[s](i);
      const T prob = std::clamp(ExplanationProbability(w), eps, T(1) - eps);
      const T t = target[i];
      sample_bce -=
          double(t * std::log(prob) + (T(1) - t) * std::log(T(1) - prob));
      if (attention_grad != nullptr) {
        // dBCE/dp * dp/dw, with dp/dw = exp(-w) = 1 - p.
        const T dprob = -t / prob + (T(1) - t) / (T(1) - prob);
        const T dw = T(explanation_weight) * inv_samples * inv_tokens * dprob *
                     std::exp(-w);
        // w is the mean over heads.
        (*attention_grad)[s].col(i).setConstant(dw / T(shape_.heads));
      }
    }
    loss.explanation += sample_bce / (length - 1);
  }
  loss.classification /= samples;
  loss.explanation /= samples;
  loss.total = loss.classification + explanation_weight * loss.explanation;
  return loss;
}

template <typename T>
LossBreakdown TaacoNetwork<T>::Loss(const NetworkBatch<T>& batch,
                                    double explanation_weight) {
  Output output;
  ForwardInternal(batch, 0.0, nullptr, output, cache_);
  return ComputeLoss(batch, output, explanation_weight, nullptr, nullptr);
}

template <typename T>
LossBreakdown TaacoNetwork<T>::ForwardBackward(const NetworkBatch<T>& batch,
                                               double explanation_weight,
                                               double dropout,
                                               Rng* dropout_rng) {
  Output output;
  Cache& cache = cache_;
  ForwardInternal(batch, dropout, dropout_rng, output, cache);
  Matrix<T> dlogits;
  std::vector<Matrix<T>> attention_grad;
  const LossBreakdown loss =
      ComputeLoss(batch, output, explanation_weight, &dlogits, &attention_grad);
  Matrix<T> dhidden;
  head_output_.Backward(cache.head_hidden, dlogits, &dhidden);
  dhidden.array() *= (cache.head_hidden_pre.array() > T(0)).template cast<T>();
  Matrix<T> dy;
  head_hidden_.Backward(cache.final_out, dhidden, &dy);
  const int num_layers = static_cast<int>(layers_.size());
  for (int l = num_layers - 1; l >= 0; --l) {
    const bool last = l + 1 == num_layers;
    Matrix<T> dx;
    layers_[l].Backward(cache.layer_inputs[l], batch.layout,
                        last ? QueryRows::kOutOnly : QueryRows::kAll,
                        cache.layers[l], dy, last ? &attention_grad : nullptr,
                        dx);
    dy = std::move(dx);
  }
  embedding_.Backward(batch, cache.embedding, dy);
  return loss;
}

template class TaacoNetwork<float>;
template class TaacoNetwork<double>;

}  // namespace taaco::nn
