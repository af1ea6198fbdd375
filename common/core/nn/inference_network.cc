#include "common/core/nn/inference_network.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/core/kernels/aligned_buffer.h"
#include "common/core/nn/layer_norm.h"
#include "common/core/nn/row_l2_normalize.h"

namespace taaco::nn {
namespace {

using RowMajorMap = Eigen::Map<const Matrix<float>>;

std::vector<float> RowOf(const Matrix<float>& m) {
  return std::vector<float>(m.data(), m.data() + m.size());
}

}  // namespace

// Grown once per thread to the largest sample seen, then reused; given
// back after a sample far larger than usual (kernels::kKeptScratchFloats).
// Rows of 64-byte aligned buffers padded to 16 floats stay off cache-line
// splits.
struct InferenceNetwork::Scratch {
  using Buffer = kernels::AlignedBuffer<float>;
  Buffer input;             // the embedded tokens
  Buffer layer_a, layer_b;  // layer outputs, ping-pong
  Buffer query, key_value, keys_transposed, scores, context;
  Buffer attention, x1, hidden, ff;
  Buffer head_hidden, logits;
  // First layer: the distinct scores, their score parts and projections,
  // and each token's index among them.
  std::vector<float> distinct_scores;
  Buffer score_parts, score_projections;
  std::vector<int> score_slot;
  // Last layer: the vectors <OUT>'s scores are taken with (d x heads, a
  // column per head), the scores (heads x n), and the attention-weighted
  // input rows (heads x d).
  Buffer score_vectors, head_scores, weighted_input;

  static void Fit(Buffer& buffer, size_t size) { buffer.Fit(size); }
  void ShrinkAfterLargeSample() {
    for (Buffer* buffer :
         {&input, &layer_a, &layer_b, &query, &key_value, &keys_transposed,
          &scores, &context, &attention, &x1, &hidden, &ff, &score_parts,
          &score_projections, &score_vectors, &head_scores, &weighted_input}) {
      buffer->ShrinkTo(kernels::kKeptScratchFloats);
    }
    if (score_slot.capacity() > kernels::kKeptScratchFloats) {
      std::vector<int>().swap(score_slot);
    }
  }
};

InferenceNetwork::PackedWeights InferenceNetwork::Pack(
    const Matrix<float>& weight, PackedWeights::Use use) const {
  return PackedWeights(weight.data(), static_cast<int>(weight.rows()),
                       static_cast<int>(weight.cols()), use, *kernels_);
}

InferenceNetwork::InferenceNetwork(const TaacoNetwork<float>& network,
                                   const Matrix<float>* projected_concepts,
                                   const kernels::Kernels& kernels)
    : kernels_(&kernels),
      width_(3 * network.shape().part_width),
      part_(network.shape().part_width),
      heads_(network.shape().heads) {
  const TokenEmbedding<float>& embedding = network.embedding();
  const int d = width_;
  const int p = part_;
  const int head_width = d / heads_;
  const int num_layers = network.shape().layers;
  Eigen::VectorXf unused_norms;
  RowL2NormalizeForward<float>(embedding.type_embedding().value, type_parts_,
                               unused_norms);
  RowL2NormalizeForward<float>(embedding.state_embedding().value, state_parts_,
                               unused_norms);
  if (projected_concepts != nullptr) concept_parts_ = *projected_concepts;
  out_token_ = RowOf(embedding.out_token().value);
  score_hidden_weight_ = RowOf(embedding.score_hidden().weight().value);
  score_hidden_bias_ = RowOf(embedding.score_hidden().bias().value);
  score_output_transposed_ =
      embedding.score_output().weight().value.transpose();
  score_output_bias_ = RowOf(embedding.score_output().bias().value);

  layers_.resize(num_layers);
  for (int l = 0; l < num_layers; ++l) {
    const EncoderLayer<float>& trained = network.layers()[l];
    const MultiHeadAttention<float>& attention = trained.attention();
    const bool first = l == 0 && num_layers > 1;
    const bool last = l + 1 == num_layers;
    Layer& layer = layers_[l];
    const Matrix<float>& key = attention.key().weight().value;
    const Matrix<float>& value = attention.value().weight().value;
    // The last layer works on <OUT>'s row only; the others on every row.
    const PackedWeights::Use use =
        last ? PackedWeights::Use::kOneRow : PackedWeights::Use::kAllTokenRows;
    if (!first) {
      layer.query = Pack(attention.query().weight().value, use);
    }
    if (!first && !last) {
      Matrix<float> key_value(2 * d, d);
      key_value << key, value;
      layer.key_value = Pack(key_value, use);
    }
    layer.query_bias = RowOf(attention.query().bias().value);
    layer.key_value_bias = RowOf(attention.key().bias().value);
    layer.value_bias = RowOf(attention.value().bias().value);
    layer.key_value_bias.insert(layer.key_value_bias.end(),
                                layer.value_bias.begin(),
                                layer.value_bias.end());
    if (last) {
      for (int h = 0; h < heads_; ++h) {
        const int col = h * head_width;
        layer.head_keys.push_back(
            Pack(Matrix<float>(key.middleRows(col, head_width).transpose())));
        layer.head_values.push_back(
            Pack(Matrix<float>(value.middleRows(col, head_width))));
      }
    }
    layer.output = Pack(attention.output().weight().value, use);
    layer.ff1 = Pack(trained.ff1().weight().value, use);
    layer.ff2 = Pack(trained.ff2().weight().value, use);
    layer.output_bias = RowOf(attention.output().bias().value);
    layer.ff1_bias = RowOf(trained.ff1().bias().value);
    layer.ff2_bias = RowOf(trained.ff2().bias().value);
    layer.norm1_gain = RowOf(trained.norm1().gain().value);
    layer.norm1_bias = RowOf(trained.norm1().bias().value);
    layer.norm2_gain = RowOf(trained.norm2().gain().value);
    layer.norm2_bias = RowOf(trained.norm2().bias().value);
  }

  if (num_layers > 1) {
    // [q | k | v] weights of the first layer, (3d x d), split by part.
    Matrix<float> all(3 * d, d);
    const MultiHeadAttention<float>& attention =
        network.layers()[0].attention();
    all << attention.query().weight().value, attention.key().weight().value,
        attention.value().weight().value;
    Eigen::RowVectorXf bias(3 * d);
    bias << Eigen::Map<const Eigen::RowVectorXf>(layers_[0].query_bias.data(),
                                                 d),
        Eigen::Map<const Eigen::RowVectorXf>(layers_[0].key_value_bias.data(),
                                             2 * d);
    first_.type_rows = type_parts_ * all.leftCols(p).transpose();
    first_.type_rows.rowwise() += bias;
    first_.state_rows = state_parts_ * all.middleCols(p, p).transpose();
    if (concept_parts_.rows() > 0) {
      first_.concept_rows = concept_parts_ * all.middleCols(p, p).transpose();
    } else {
      first_.middle = Pack(Matrix<float>(all.middleCols(p, p)));
    }
    first_.score = Pack(Matrix<float>(all.rightCols(p)));
    const Eigen::RowVectorXf out_row =
        Eigen::Map<const Eigen::RowVectorXf>(out_token_.data(), d) *
            all.transpose() +
        bias;
    first_.out_row.assign(out_row.data(), out_row.data() + out_row.size());
  }

  head_hidden_ = Pack(network.head_hidden().weight().value);
  head_hidden_bias_ = RowOf(network.head_hidden().bias().value);
  head_output_ = Pack(network.head_output().weight().value);
  head_output_bias_ = RowOf(network.head_output().bias().value);
}

void InferenceNetwork::Embed(const std::vector<TokenSpec>& tokens,
                             const float* middle_texts, float* x,
                             Scratch& s) const {
  const int p = part_;
  const int hidden_width = static_cast<int>(score_hidden_bias_.size());
  const size_t n = tokens.size();
  s.distinct_scores.clear();
  s.score_slot.assign(n, -1);
  for (size_t r = 0; r < n; ++r) {
    const TokenSpec& token = tokens[r];
    if (token.kind != TokenKind::kConcept && token.kind != TokenKind::kState)
      continue;
    // Scores are ratings on a 10-point scale and state values are 0 or 1,
    // so a linear search over the few distinct ones is enough.
    const auto found = std::find(s.distinct_scores.begin(),
                                 s.distinct_scores.end(), token.value);
    s.score_slot[r] = static_cast<int>(found - s.distinct_scores.begin());
    if (found == s.distinct_scores.end())
      s.distinct_scores.push_back(token.value);
  }
  // The score part: 1 -> 16 -> ReLU -> part, then unit length.
  const size_t distinct = s.distinct_scores.size();
  Scratch::Fit(s.score_parts, distinct * p);
  for (size_t v = 0; v < distinct; ++v) {
    float* score = s.score_parts.data() + v * p;
    std::copy(score_output_bias_.begin(), score_output_bias_.end(), score);
    for (int k = 0; k < hidden_width; ++k) {
      const float h =
          std::max(0.f, score_hidden_weight_[k] * s.distinct_scores[v] +
                            score_hidden_bias_[k]);
      const float* weights = score_output_transposed_.row(k).data();
      for (int j = 0; j < p; ++j) score[j] += h * weights[j];
    }
    float norm = 0;
    for (int j = 0; j < p; ++j) norm += score[j] * score[j];
    const float inv_norm = 1.f / std::max(std::sqrt(norm), float(kMinRowNorm));
    for (int j = 0; j < p; ++j) score[j] *= inv_norm;
  }
  for (size_t r = 0; r < n; ++r) {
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
                              ? middle_texts + token.text_row * p
                              : state_parts_.row(token.state_index).data();
    const float* score = s.score_parts.data() + s.score_slot[r] * p;
    std::copy(type_part, type_part + p, row);
    std::copy(middle, middle + p, row + p);
    std::copy(score, score + p, row + 2 * p);
  }
}

void InferenceNetwork::FirstLayerProjections(
    const std::vector<TokenSpec>& tokens, const Matrix<float>& text_rows,
    Scratch& s) const {
  const int d = width_;
  const int n = static_cast<int>(tokens.size());
  const int distinct = static_cast<int>(s.distinct_scores.size());
  Scratch::Fit(s.score_projections, static_cast<size_t>(distinct) * 3 * d);
  Scratch::Fit(s.query, static_cast<size_t>(n) * d);
  Scratch::Fit(s.key_value, static_cast<size_t>(n) * 2 * d);
  first_.score.Multiply(distinct, s.score_parts.data(), part_, nullptr,
                        s.score_projections.data(), 3 * d);
  using Row = Eigen::Map<const Eigen::ArrayXf>;
  for (int r = 0; r < n; ++r) {
    const TokenSpec& token = tokens[r];
    Eigen::Map<Eigen::ArrayXf> query(s.query.data() + r * d, d);
    Eigen::Map<Eigen::ArrayXf> key_value(s.key_value.data() + r * 2 * d, 2 * d);
    if (token.kind == TokenKind::kOut) {
      query = Row(first_.out_row.data(), d);
      key_value = Row(first_.out_row.data() + d, 2 * d);
      continue;
    }
    if (token.kind == TokenKind::kPadding) {  // a zero row: the biases
      query = Row(layers_[0].query_bias.data(), d);
      key_value = Row(layers_[0].key_value_bias.data(), 2 * d);
      continue;
    }
    const bool is_concept = token.kind == TokenKind::kConcept;
    const float* type_row =
        first_.type_rows.row(is_concept ? token.type_slot : kStateTypeSlot)
            .data();
    const float* middle_row =
        is_concept ? text_rows.row(token.text_row).data()
                   : first_.state_rows.row(token.state_index).data();
    const float* score_row =
        s.score_projections.data() + s.score_slot[r] * 3 * d;
    query = Row(type_row, d) + Row(middle_row, d) + Row(score_row, d);
    key_value = Row(type_row + d, 2 * d) + Row(middle_row + d, 2 * d) +
                Row(score_row + d, 2 * d);
  }
}

void InferenceNetwork::AttendAll(int n, Scratch& s) const {
  const int d = width_;
  const int head_width = d / heads_;
  const float scale = 1.f / std::sqrt(static_cast<float>(head_width));
  const int padded = (n + 15) / 16 * 16;
  Scratch::Fit(s.keys_transposed, static_cast<size_t>(n) * d);
  Scratch::Fit(s.scores, static_cast<size_t>(n) * padded);
  Scratch::Fit(s.context, static_cast<size_t>(n) * d);
  // Keys as columns, so that a query's scores are one product row.
  Eigen::Map<Matrix<float>>(s.keys_transposed.data(), d, n) =
      Eigen::Map<const Matrix<float>, 0, Eigen::OuterStride<>>(
          s.key_value.data(), n, d, Eigen::OuterStride<>(2 * d))
          .transpose();
  for (int h = 0; h < heads_; ++h) {
    const int col = h * head_width;
    kernels_->multiply_float(n, head_width, n, s.query.data() + col, d,
                             s.keys_transposed.data() + col * n, n, nullptr,
                             s.scores.data(), padded);
    kernels_->softmax_rows(n, n, padded, scale, s.scores.data());
    kernels_->multiply_float(n, n, head_width, s.scores.data(), padded,
                             s.key_value.data() + d + col, 2 * d, nullptr,
                             s.context.data() + col, d);
  }
}

void InferenceNetwork::AttendFromOut(const Layer& layer, int n, const float* x,
                                     Scratch& s, float* out_attention) const {
  const int d = width_;
  const int head_width = d / heads_;
  const float scale = 1.f / std::sqrt(static_cast<float>(head_width));
  Scratch::Fit(s.query, d);
  Scratch::Fit(s.score_vectors, static_cast<size_t>(d) * heads_);
  Scratch::Fit(s.scores, static_cast<size_t>(n) * heads_);
  Scratch::Fit(s.head_scores, static_cast<size_t>(heads_) * n);
  Scratch::Fit(s.weighted_input, static_cast<size_t>(heads_) * d);
  Scratch::Fit(s.context, d);
  layer.query.Multiply(1, x, d, layer.query_bias.data(), s.query.data(), d);
  // score_i = q_h . (W_h x_i + b_h) = (W_h^T q_h) . x_i + (q_h . b_h): one
  // vector per head, in column h, and the scores of all heads in one
  // product over the input rows.
  for (int h = 0; h < heads_; ++h) {
    layer.head_keys[h].Multiply(1, s.query.data() + h * head_width, head_width,
                                nullptr, s.context.data(), d);
    for (int j = 0; j < d; ++j) {
      s.score_vectors.data()[j * heads_ + h] = s.context.data()[j];
    }
  }
  kernels_->multiply_float(n, d, heads_, x, d, s.score_vectors.data(), heads_,
                           nullptr, s.scores.data(), heads_);
  for (int h = 0; h < heads_; ++h) {
    for (int i = 0; i < n; ++i) {
      s.head_scores.data()[h * n + i] = s.scores.data()[i * heads_ + h];
    }
  }
  kernels_->softmax_rows(heads_, n, n, scale, s.head_scores.data());
  std::fill(out_attention, out_attention + n, 0.f);
  for (int h = 0; h < heads_; ++h) {
    const float* attention = s.head_scores.data() + h * n;
    for (int i = 0; i < n; ++i) out_attention[i] += attention[i] / heads_;
  }
  // sum_i a_i (V_h x_i + c_h) = V_h (sum_i a_i x_i) + c_h.
  kernels_->multiply_float(heads_, n, d, s.head_scores.data(), n, x, d, nullptr,
                           s.weighted_input.data(), d);
  for (int h = 0; h < heads_; ++h) {
    const int col = h * head_width;
    layer.head_values[h].Multiply(1, s.weighted_input.data() + h * d, d,
                                  layer.value_bias.data() + col,
                                  s.context.data() + col, d);
  }
}

void InferenceNetwork::FinishLayer(const Layer& layer, int rows, const float* x,
                                   float* y, Scratch& s) const {
  const int d = width_;
  const int ff_width = layer.ff1.out();
  Scratch::Fit(s.attention, static_cast<size_t>(rows) * d);
  Scratch::Fit(s.x1, static_cast<size_t>(rows) * d);
  Scratch::Fit(s.hidden, static_cast<size_t>(rows) * ff_width);
  Scratch::Fit(s.ff, static_cast<size_t>(rows) * d);
  layer.output.Multiply(rows, s.context.data(), d, layer.output_bias.data(),
                        s.attention.data(), d);
  const float epsilon = static_cast<float>(kLayerNormEpsilon);
  for (int r = 0; r < rows; ++r) {
    kernels_->add_and_normalize(
        d, x + r * d, s.attention.data() + r * d, layer.norm1_gain.data(),
        layer.norm1_bias.data(), epsilon, s.x1.data() + r * d);
  }
  layer.ff1.Multiply(rows, s.x1.data(), d, layer.ff1_bias.data(),
                     s.hidden.data(), ff_width);
  float* hidden = s.hidden.data();
  for (int i = 0; i < rows * ff_width; ++i)
    hidden[i] = std::max(hidden[i], 0.f);
  layer.ff2.Multiply(rows, s.hidden.data(), ff_width, layer.ff2_bias.data(),
                     s.ff.data(), d);
  for (int r = 0; r < rows; ++r) {
    kernels_->add_and_normalize(d, s.x1.data() + r * d, s.ff.data() + r * d,
                                layer.norm2_gain.data(),
                                layer.norm2_bias.data(), epsilon, y + r * d);
  }
}

void InferenceNetwork::Forward(const std::vector<TokenSpec>& tokens,
                               Output& output) const {
  Run(tokens, concept_parts_.data(), first_.concept_rows, output);
}

void InferenceNetwork::Forward(const std::vector<TokenSpec>& tokens,
                               const Matrix<float>& projected_texts,
                               Output& output) const {
  Matrix<float> text_rows;
  if (layers_.size() > 1 && projected_texts.rows() > 0) {
    text_rows.resize(projected_texts.rows(), 3 * width_);
    first_.middle.Multiply(static_cast<int>(projected_texts.rows()),
                           projected_texts.data(), part_, nullptr,
                           text_rows.data(), 3 * width_);
  }
  Run(tokens, projected_texts.data(), text_rows, output);
}

void InferenceNetwork::Run(const std::vector<TokenSpec>& tokens,
                           const float* middle_texts,
                           const Matrix<float>& text_rows,
                           Output& output) const {
  thread_local Scratch scratch;
  Scratch& s = scratch;
  const int n = static_cast<int>(tokens.size());
  const int d = width_;
  Scratch::Fit(s.input, static_cast<size_t>(n) * d);
  Scratch::Fit(s.layer_a, static_cast<size_t>(n) * d);
  Scratch::Fit(s.layer_b, static_cast<size_t>(n) * d);
  Embed(tokens, middle_texts, s.input.data(), s);
  output.out_attention.assign(n, 0.f);
  const float* input = s.input.data();
  float* out = s.layer_a.data();
  for (size_t l = 0; l < layers_.size(); ++l) {
    const Layer& layer = layers_[l];
    if (l + 1 == layers_.size()) {
      AttendFromOut(layer, n, input, s, output.out_attention.data());
      FinishLayer(layer, 1, input, out, s);
    } else {
      if (l == 0) {
        FirstLayerProjections(tokens, text_rows, s);
      } else {
        Scratch::Fit(s.query, static_cast<size_t>(n) * d);
        Scratch::Fit(s.key_value, static_cast<size_t>(n) * 2 * d);
        layer.query.Multiply(n, input, d, layer.query_bias.data(),
                             s.query.data(), d);
        layer.key_value.Multiply(n, input, d, layer.key_value_bias.data(),
                                 s.key_value.data(), 2 * d);
      }
      AttendAll(n, s);
      FinishLayer(layer, n, input, out, s);
    }
    input = out;
    out = out == s.layer_a.data() ? s.layer_b.data() : s.layer_a.data();
  }
  // `input` now holds the last layer's <OUT> row.
  Scratch::Fit(s.head_hidden, head_hidden_.out());
  Scratch::Fit(s.logits, head_output_.out());
  head_hidden_.Multiply(1, input, d, head_hidden_bias_.data(),
                        s.head_hidden.data(), head_hidden_.out());
  for (int i = 0; i < head_hidden_.out(); ++i) {
    s.head_hidden.data()[i] = std::max(s.head_hidden.data()[i], 0.f);
  }
  head_output_.Multiply(1, s.head_hidden.data(), head_hidden_.out(),
                        head_output_bias_.data(), s.logits.data(),
                        head_output_.out());
  for (int c = 0; c < 4; ++c) output.logits[c] = s.logits.data()[c];
  s.ShrinkAfterLargeSample();
}

}  // namespace taaco::nn
