#include "common/core/inference_network.h"

#include <cmath>
#include <string>

#include "absl/container/flat_hash_map.h"
#include "common/core/layer_norm.h"
#include "common/core/row_l2_normalize.h"

namespace taaco::nn {
namespace {

std::vector<float> RowOf(const Matrix<float>& m) {
  return std::vector<float>(m.data(), m.data() + m.size());
}

// y = LN(a + b) for one row of `width`.
void AddAndNormalize(int width, const float* a, const float* b,
                     const std::vector<float>& gain,
                     const std::vector<float>& bias, float* y) {
  Eigen::Map<Eigen::ArrayXf> out(y, width);
  out = Eigen::Map<const Eigen::ArrayXf>(a, width) +
        Eigen::Map<const Eigen::ArrayXf>(b, width);
  const float mean = out.mean();
  out -= mean;
  const float inv_std =
      1.f / std::sqrt(out.square().mean() + float(kLayerNormEpsilon));
  out = out * inv_std * Eigen::Map<const Eigen::ArrayXf>(gain.data(), width) +
        Eigen::Map<const Eigen::ArrayXf>(bias.data(), width);
}

}  // namespace

// Grown once per thread to the largest sample seen, then reused. Buffers
// are 64-byte aligned, so that rows padded to 16 floats are whole vectors
// for Eigen too (an unaligned row would send its ends to scalar code).
struct InferenceNetwork::Scratch {
  using Buffer = std::vector<float, Eigen::aligned_allocator<float>>;
  Buffer input;             // the embedded tokens
  Buffer layer_a, layer_b;  // layer outputs, ping-pong
  Buffer query, key_value, keys_transposed, scores, context;
  Buffer attention, x1, hidden, ff;
  Buffer head_hidden, logits;

  static void Fit(Buffer& buffer, size_t size) {
    if (buffer.size() < size) buffer.resize(size);
  }
};

InferenceNetwork::InferenceNetwork(const TaacoNetwork<float>& network)
    : width_(3 * network.shape().part_width),
      part_(network.shape().part_width),
      heads_(network.shape().heads) {
  absl::flat_hash_map<std::string, const Matrix<float>*> params;
  for (const Param<float>* param : network.Params()) {
    params[param->name] = &param->value;
  }
  auto get = [&](const std::string& name) -> const Matrix<float>& {
    return *params.at(name);
  };
  Eigen::VectorXf unused_norms;
  RowL2NormalizeForward<float>(get("embedding.type"), type_parts_,
                               unused_norms);
  RowL2NormalizeForward<float>(get("embedding.state"), state_parts_,
                               unused_norms);
  out_token_ = RowOf(get("embedding.out_token"));
  score_hidden_weight_ = RowOf(get("embedding.score_projector.0.weight"));
  score_hidden_bias_ = RowOf(get("embedding.score_projector.0.bias"));
  score_output_transposed_ =
      get("embedding.score_projector.2.weight").transpose();
  score_output_bias_ = RowOf(get("embedding.score_projector.2.bias"));
  layers_.resize(network.shape().layers);
  for (int l = 0; l < network.shape().layers; ++l) {
    const std::string prefix = "encoder.layers." + std::to_string(l) + ".";
    const std::string attention = prefix + "self_attn.";
    Layer& layer = layers_[l];
    layer.query = HalfWeights(get(attention + "q.weight"));
    Matrix<float> key_value(2 * width_, width_);
    key_value << get(attention + "k.weight"), get(attention + "v.weight");
    layer.key_value = HalfWeights(key_value);
    layer.output = HalfWeights(get(attention + "out.weight"));
    layer.ff1 = HalfWeights(get(prefix + "linear1.weight"));
    layer.ff2 = HalfWeights(get(prefix + "linear2.weight"));
    layer.query_bias = RowOf(get(attention + "q.bias"));
    layer.key_value_bias = RowOf(get(attention + "k.bias"));
    const std::vector<float> value_bias = RowOf(get(attention + "v.bias"));
    layer.key_value_bias.insert(layer.key_value_bias.end(), value_bias.begin(),
                                value_bias.end());
    layer.output_bias = RowOf(get(attention + "out.bias"));
    layer.ff1_bias = RowOf(get(prefix + "linear1.bias"));
    layer.ff2_bias = RowOf(get(prefix + "linear2.bias"));
    layer.norm1_gain = RowOf(get(prefix + "norm1.weight"));
    layer.norm1_bias = RowOf(get(prefix + "norm1.bias"));
    layer.norm2_gain = RowOf(get(prefix + "norm2.weight"));
    layer.norm2_bias = RowOf(get(prefix + "norm2.bias"));
  }
  head_hidden_ = HalfWeights(get("head.0.weight"));
  head_hidden_bias_ = RowOf(get("head.0.bias"));
  head_output_ = HalfWeights(get("head.2.weight"));
  head_output_bias_ = RowOf(get("head.2.bias"));
}

void InferenceNetwork::RunLayer(const Layer& layer, int n, bool out_only,
                                const float* x, float* y, Scratch& s,
                                float* out_attention) const {
  const int d = width_;
  const int head_width = d / heads_;
  const float scale = 1.f / std::sqrt(static_cast<float>(head_width));
  const int queries = out_only ? 1 : n;  // <OUT> is row 0
  const int ff_width = layer.ff1.out();
  Scratch::Fit(s.query, static_cast<size_t>(queries) * d);
  Scratch::Fit(s.key_value, static_cast<size_t>(n) * 2 * d);
  Scratch::Fit(s.keys_transposed, static_cast<size_t>(n) * d);
  // Score rows padded to whole vectors: the padding holds a score far below
  // the row's maximum, so exp runs vectorized over the row and the padding
  // adds (next to) nothing.
  const int padded = (n + 15) / 16 * 16;
  Scratch::Fit(s.scores, static_cast<size_t>(queries) * padded);
  Scratch::Fit(s.context, static_cast<size_t>(queries) * d);
  Scratch::Fit(s.attention, static_cast<size_t>(queries) * d);
  Scratch::Fit(s.x1, static_cast<size_t>(queries) * d);
  Scratch::Fit(s.hidden, static_cast<size_t>(queries) * ff_width);
  Scratch::Fit(s.ff, static_cast<size_t>(queries) * d);

  MultiplyHalf(queries, x, d, layer.query, layer.query_bias.data(),
               s.query.data(), d);
  MultiplyHalf(n, x, d, layer.key_value, layer.key_value_bias.data(),
               s.key_value.data(), 2 * d);
  // Keys as columns, so that a query's scores are one product row.
  Eigen::Map<Matrix<float>>(s.keys_transposed.data(), d, n) =
      Eigen::Map<const Matrix<float>, 0, Eigen::OuterStride<>>(
          s.key_value.data(), n, d, Eigen::OuterStride<>(2 * d))
          .transpose();
  if (out_attention != nullptr)
    std::fill(out_attention, out_attention + n, 0.f);
  for (int h = 0; h < heads_; ++h) {
    const int col = h * head_width;
    MultiplyFloat(queries, head_width, n, s.query.data() + col, d,
                  s.keys_transposed.data() + col * n, n, s.scores.data(),
                  padded);
    for (int r = 0; r < queries; ++r) {
      float* scores = s.scores.data() + r * padded;
      const float max_score =
          Eigen::Map<const Eigen::ArrayXf>(scores, n).maxCoeff();
      std::fill(scores + n, scores + padded, max_score - 1e4f);
      Eigen::Map<Eigen::ArrayXf> row(scores, padded);
      row = ((row - max_score) * scale).exp();
      row /= row.sum();
    }
    if (out_attention != nullptr) {
      Eigen::Map<Eigen::ArrayXf>(out_attention, n) +=
          Eigen::Map<const Eigen::ArrayXf>(s.scores.data(), n) / heads_;
    }
    MultiplyFloat(queries, n, head_width, s.scores.data(), padded,
                  s.key_value.data() + d + col, 2 * d, s.context.data() + col,
                  d);
  }
  MultiplyHalf(queries, s.context.data(), d, layer.output,
               layer.output_bias.data(), s.attention.data(), d);
  for (int r = 0; r < queries; ++r) {
    AddAndNormalize(d, x + r * d, s.attention.data() + r * d, layer.norm1_gain,
                    layer.norm1_bias, s.x1.data() + r * d);
  }
  MultiplyHalf(queries, s.x1.data(), d, layer.ff1, layer.ff1_bias.data(),
               s.hidden.data(), ff_width);
  for (int i = 0; i < queries * ff_width; ++i) {
    s.hidden[i] = std::max(s.hidden[i], 0.f);
  }
  MultiplyHalf(queries, s.hidden.data(), ff_width, layer.ff2,
               layer.ff2_bias.data(), s.ff.data(), d);
  for (int r = 0; r < queries; ++r) {
    AddAndNormalize(d, s.x1.data() + r * d, s.ff.data() + r * d,
                    layer.norm2_gain, layer.norm2_bias, y + r * d);
  }
}

void InferenceNetwork::Embed(const std::vector<TokenSpec>& tokens,
                             const Matrix<float>& projected_texts,
                             float* x) const {
  const int p = part_;
  const int hidden_width = static_cast<int>(score_hidden_bias_.size());
  for (size_t r = 0; r < tokens.size(); ++r) {
    const TokenSpec& token = tokens[r];
    float* row = x + r * width_;
    if (token.kind == TokenKind::kOut) {
      std::copy(out_token_.begin(), out_token_.end(), row);
      continue;
    }
    if (token.kind == TokenKind::kPadding) {
      std::fill(row, row + width_, 0.f);
      continue;
    }
    const bool is_concept = token.kind == TokenKind::kConcept;
    const float* type_part =
        type_parts_.row(is_concept ? token.type_slot : kStateTypeSlot).data();
    const float* middle = is_concept
                              ? projected_texts.row(token.text_row).data()
                              : state_parts_.row(token.state_index).data();
    std::copy(type_part, type_part + p, row);
    std::copy(middle, middle + p, row + p);
    // The score part: 1 -> 16 -> ReLU -> part, then unit length.
    float* score = row + 2 * p;
    std::copy(score_output_bias_.begin(), score_output_bias_.end(), score);
    for (int k = 0; k < hidden_width; ++k) {
      const float h = std::max(
          0.f, score_hidden_weight_[k] * token.value + score_hidden_bias_[k]);
      const float* weights = score_output_transposed_.row(k).data();
      for (int j = 0; j < p; ++j) score[j] += h * weights[j];
    }
    float norm = 0;
    for (int j = 0; j < p; ++j) norm += score[j] * score[j];
    const float inv_norm = 1.f / std::max(std::sqrt(norm), float(kMinRowNorm));
    for (int j = 0; j < p; ++j) score[j] *= inv_norm;
  }
}

void InferenceNetwork::Forward(const std::vector<TokenSpec>& tokens,
                               const Matrix<float>& projected_texts,
                               Output& output) const {
  thread_local Scratch scratch;
  Scratch& s = scratch;
  const int n = static_cast<int>(tokens.size());
  const int d = width_;
  Scratch::Fit(s.input, static_cast<size_t>(n) * d);
  Scratch::Fit(s.layer_a, static_cast<size_t>(n) * d);
  Scratch::Fit(s.layer_b, static_cast<size_t>(n) * d);
  Embed(tokens, projected_texts, s.input.data());
  output.out_attention.assign(n, 0.f);
  const float* input = s.input.data();
  float* out = s.layer_a.data();
  for (size_t l = 0; l < layers_.size(); ++l) {
    const bool last = l + 1 == layers_.size();
    RunLayer(layers_[l], n, last, input, out, s,
             last ? output.out_attention.data() : nullptr);
    input = out;
    out = out == s.layer_a.data() ? s.layer_b.data() : s.layer_a.data();
  }
  // `input` now holds the last layer's <OUT> row.
  Scratch::Fit(s.head_hidden, head_hidden_.out());
  Scratch::Fit(s.logits, head_output_.stride());
  MultiplyHalf(1, input, d, head_hidden_, head_hidden_bias_.data(),
               s.head_hidden.data(), head_hidden_.out());
  for (int i = 0; i < head_hidden_.out(); ++i) {
    s.head_hidden[i] = std::max(s.head_hidden[i], 0.f);
  }
  MultiplyHalf(1, s.head_hidden.data(), head_hidden_.out(), head_output_,
               head_output_bias_.data(), s.logits.data(), head_output_.out());
  for (int c = 0; c < 4; ++c) output.logits[c] = s.logits[c];
}

}  // namespace taaco::nn
