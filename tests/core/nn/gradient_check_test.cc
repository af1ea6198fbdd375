// Finite-difference checks, in double precision, of every hand-written
// backward pass: each layer on its own and the whole two-term loss.
#include <functional>
#include <random>

#include "common/core/nn/encoder_layer.h"
#include "common/core/nn/layer_norm.h"
#include "common/core/nn/linear.h"
#include "common/core/nn/multi_head_attention.h"
#include "common/core/nn/row_l2_normalize.h"
#include "common/core/nn/taaco_network.h"
#include "common/core/nn/token_embedding.h"
#include "gtest/gtest.h"

namespace taaco::nn {
namespace {

using Mat = Matrix<double>;

Mat RandomMatrix(int rows, int cols, Rng& rng) {
  std::normal_distribution<double> dist(0, 1);
  Mat m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = dist(rng);
  return m;
}

// Compares analytic gradient entries with central differences of `loss`
// with respect to `values` (perturbed in place). Checks up to `max_checks`
// entries spread over the tensor.
void ExpectGradientMatches(Mat& values, const Mat& analytic,
                           const std::function<double()>& loss,
                           const std::string& what, int max_checks = 40) {
  ASSERT_EQ(values.rows(), analytic.rows()) << what;
  ASSERT_EQ(values.cols(), analytic.cols()) << what;
  const Eigen::Index n = values.size();
  const Eigen::Index stride = std::max<Eigen::Index>(1, n / max_checks);
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < n; i += stride) {
    const double saved = values.data()[i];
    values.data()[i] = saved + h;
    const double plus = loss();
    values.data()[i] = saved - h;
    const double minus = loss();
    values.data()[i] = saved;
    const double numeric = (plus - minus) / (2 * h);
    const double exact = analytic.data()[i];
    // Relative tolerance, with an absolute floor for entries whose true
    // gradient is zero (e.g. key biases, to which softmax is invariant).
    const double tolerance =
        1e-7 + 1e-5 * std::max(std::abs(numeric), std::abs(exact));
    EXPECT_LT(std::abs(numeric - exact), tolerance)
        << what << "[" << i << "]: numeric " << numeric << " analytic "
        << exact;
  }
}

void ExpectParamGradients(const std::vector<Param<double>*>& params,
                          const std::function<double()>& loss) {
  for (Param<double>* param : params) {
    const Mat analytic = param->grad;
    ExpectGradientMatches(param->value, analytic, loss, param->name);
  }
}

TEST(GradientCheck, Linear) {
  Rng rng(1);
  Linear<double> layer;
  layer.Init("lin", 5, 4, rng);
  Mat x = RandomMatrix(3, 5, rng);
  const Mat r = RandomMatrix(3, 4, rng);
  auto loss = [&] {
    Mat y;
    layer.Forward(x, y);
    return (y.array() * r.array()).sum();
  };
  Mat dx;
  layer.Backward(x, r, &dx);
  std::vector<Param<double>*> params;
  layer.CollectParams(params);
  ExpectParamGradients(params, loss);
  ExpectGradientMatches(x, dx, loss, "x");
}

TEST(GradientCheck, LayerNorm) {
  Rng rng(2);
  LayerNorm<double> norm;
  norm.Init("ln", 6);
  std::vector<Param<double>*> params;
  norm.CollectParams(params);
  for (Param<double>* p : params) p->value = RandomMatrix(1, 6, rng);
  Mat x = RandomMatrix(4, 6, rng);
  const Mat r = RandomMatrix(4, 6, rng);
  auto loss = [&] {
    Mat y;
    LayerNorm<double>::Cache cache;
    norm.Forward(x, y, cache);
    return (y.array() * r.array()).sum();
  };
  Mat y, dx;
  LayerNorm<double>::Cache cache;
  norm.Forward(x, y, cache);
  norm.Backward(cache, r, dx);
  ExpectParamGradients(params, loss);
  ExpectGradientMatches(x, dx, loss, "x");
}

TEST(GradientCheck, RowL2Normalize) {
  Rng rng(3);
  Mat x = RandomMatrix(4, 7, rng);
  const Mat r = RandomMatrix(4, 7, rng);
  auto loss = [&] {
    Mat y;
    Eigen::VectorXd norms;
    RowL2NormalizeForward<double>(x, y, norms);
    return (y.array() * r.array()).sum();
  };
  Mat y, dx;
  Eigen::VectorXd norms;
  RowL2NormalizeForward<double>(x, y, norms);
  RowL2NormalizeBackward<double>(y, norms, r, dx);
  ExpectGradientMatches(x, dx, loss, "x");
}

SequenceLayout TwoSampleLayout() {
  SequenceLayout layout;
  layout.offsets = {0, 5};
  layout.lengths = {5, 3};
  layout.num_rows = 8;
  return layout;
}

Mat OutRows(const Mat& x, const SequenceLayout& layout) {
  Mat out(layout.num_samples(), x.cols());
  for (int s = 0; s < layout.num_samples(); ++s) {
    out.row(s) = x.row(layout.offsets[s]);
  }
  return out;
}

class AttentionGradientCheck : public ::testing::TestWithParam<QueryRows> {};

TEST_P(AttentionGradientCheck, MatchesFiniteDifferences) {
  const QueryRows mode = GetParam();
  Rng rng(4);
  MultiHeadAttention<double> attention;
  attention.Init("mha", 6, 2, rng);
  const SequenceLayout layout = TwoSampleLayout();
  Mat x = RandomMatrix(layout.num_rows, 6, rng);
  const int queries = mode == QueryRows::kAll ? layout.num_rows : 2;
  const Mat r = RandomMatrix(queries, 6, rng);
  // A gradient on the <OUT> attention probabilities, as the explanation loss
  // gives, in the <OUT>-only mode.
  std::vector<Mat> attention_weights = {RandomMatrix(2, 5, rng),
                                        RandomMatrix(2, 3, rng)};
  auto loss = [&] {
    const Mat xq = mode == QueryRows::kAll ? x : OutRows(x, layout);
    Mat y;
    MultiHeadAttention<double>::Cache cache;
    attention.Forward(x, xq, layout, mode, y, cache);
    double value = (y.array() * r.array()).sum();
    if (mode == QueryRows::kOutOnly) {
      for (int s = 0; s < 2; ++s) {
        for (int h = 0; h < 2; ++h) {
          value += (cache.attention[s * 2 + h].row(0).array() *
                    attention_weights[s].row(h).array())
                       .sum();
        }
      }
    }
    return value;
  };
  const Mat xq = mode == QueryRows::kAll ? x : OutRows(x, layout);
  Mat y, dx, dxq;
  MultiHeadAttention<double>::Cache cache;
  attention.Forward(x, xq, layout, mode, y, cache);
  attention.Backward(x, xq, layout, mode, cache, r,
                     mode == QueryRows::kOutOnly ? &attention_weights : nullptr,
                     dx, dxq);
  // x feeds keys/values directly and queries through xq.
  Mat total_dx = dx;
  if (mode == QueryRows::kAll) {
    total_dx += dxq;
  } else {
    for (int s = 0; s < 2; ++s) total_dx.row(layout.offsets[s]) += dxq.row(s);
  }
  std::vector<Param<double>*> params;
  attention.CollectParams(params);
  ExpectParamGradients(params, loss);
  ExpectGradientMatches(x, total_dx, loss, "x");
}

TEST_P(AttentionGradientCheck, EncoderLayerMatchesFiniteDifferences) {
  const QueryRows mode = GetParam();
  Rng rng(5);
  EncoderLayer<double> layer;
  layer.Init("enc", 6, 2, 10, rng);
  const SequenceLayout layout = TwoSampleLayout();
  Mat x = RandomMatrix(layout.num_rows, 6, rng);
  const int queries = mode == QueryRows::kAll ? layout.num_rows : 2;
  const Mat r = RandomMatrix(queries, 6, rng);
  auto loss = [&] {
    Mat y;
    EncoderLayer<double>::Cache cache;
    layer.Forward(x, layout, mode, 0.0, nullptr, y, cache);
    return (y.array() * r.array()).sum();
  };
  Mat y, dx;
  EncoderLayer<double>::Cache cache;
  layer.Forward(x, layout, mode, 0.0, nullptr, y, cache);
  layer.Backward(x, layout, mode, cache, r, nullptr, dx);
  std::vector<Param<double>*> params;
  layer.CollectParams(params);
  ExpectParamGradients(params, loss);
  ExpectGradientMatches(x, dx, loss, "x");
}

TEST(GradientCheck, EncoderLayerWithFixedDropoutMasks) {
  // Dropout masks are drawn from the rng; re-seeding it before every pass
  // makes the masks identical, so the check covers the masked paths too.
  Rng init_rng(6);
  EncoderLayer<double> layer;
  layer.Init("enc", 6, 2, 10, init_rng);
  const SequenceLayout layout = TwoSampleLayout();
  Mat x = RandomMatrix(layout.num_rows, 6, init_rng);
  const Mat r = RandomMatrix(layout.num_rows, 6, init_rng);
  auto loss = [&] {
    Rng rng(99);
    Mat y;
    EncoderLayer<double>::Cache cache;
    layer.Forward(x, layout, QueryRows::kAll, 0.3, &rng, y, cache);
    return (y.array() * r.array()).sum();
  };
  Rng rng(99);
  Mat y, dx;
  EncoderLayer<double>::Cache cache;
  layer.Forward(x, layout, QueryRows::kAll, 0.3, &rng, y, cache);
  layer.Backward(x, layout, QueryRows::kAll, cache, r, nullptr, dx);
  std::vector<Param<double>*> params;
  layer.CollectParams(params);
  ExpectParamGradients(params, loss);
  ExpectGradientMatches(x, dx, loss, "x");
}

INSTANTIATE_TEST_SUITE_P(BothQueryModes, AttentionGradientCheck,
                         ::testing::Values(QueryRows::kAll,
                                           QueryRows::kOutOnly));

// A small batch of three samples of different lengths: <OUT>, concept
// tokens of several types and scores, and state tokens of all three values.
NetworkBatch<double> SmallBatch(const Mat* texts) {
  NetworkBatch<double> batch;
  auto add_sample = [&](std::vector<TokenSpec> tokens) {
    batch.layout.offsets.push_back(static_cast<int>(batch.tokens.size()));
    batch.layout.lengths.push_back(static_cast<int>(tokens.size()));
    batch.tokens.insert(batch.tokens.end(), tokens.begin(), tokens.end());
  };
  const TokenSpec out{TokenKind::kOut, 0, 0, 0, 0};
  add_sample({out,
              {TokenKind::kConcept, 0, 0, 0, 0.9f},
              {TokenKind::kConcept, 2, 1, 0, 0.2f},
              {TokenKind::kConcept, 2, 2, 0, 0.5f},
              {TokenKind::kState, kStateTypeSlot, 0, 0, 1.0f},
              {TokenKind::kState, kStateTypeSlot, 0, 1, 0.0f}});
  add_sample({out,
              {TokenKind::kConcept, 1, 3, 0, 0.1f},
              {TokenKind::kState, kStateTypeSlot, 0, 0, -1.0f},
              {TokenKind::kState, kStateTypeSlot, 0, 2, 1.0f}});
  add_sample({out,
              {TokenKind::kConcept, 3, 0, 0, 0.7f},
              {TokenKind::kConcept, 0, 2, 0, 0.3f},
              {TokenKind::kState, kStateTypeSlot, 0, 1, -1.0f}});
  batch.layout.num_rows = static_cast<int>(batch.tokens.size());
  batch.text_embeddings = texts;
  batch.labels = {0, 3, 2};
  batch.explanation_positions = {{1, 4}, {}, {2}};
  batch.has_explanation = {1, 0, 1};
  return batch;
}

TEST(GradientCheck, TokenEmbedding) {
  Rng rng(7);
  TokenEmbedding<double> embedding;
  embedding.Init(/*text_dim=*/5, /*num_states=*/3, /*part_width=*/4, rng);
  const Mat texts = RandomMatrix(4, 5, rng);
  const NetworkBatch<double> batch = SmallBatch(&texts);
  const Mat r = RandomMatrix(batch.layout.num_rows, 12, rng);
  auto loss = [&] {
    Mat x;
    TokenEmbedding<double>::Cache cache;
    embedding.Forward(batch, x, cache);
    return (x.array() * r.array()).sum();
  };
  Mat x;
  TokenEmbedding<double>::Cache cache;
  embedding.Forward(batch, x, cache);
  embedding.Backward(batch, cache, r);
  std::vector<Param<double>*> params;
  embedding.CollectParams(params);
  ExpectParamGradients(params, loss);
}

TEST(GradientCheck, WholeLossBothTerms) {
  Rng rng(8);
  NetworkShape shape;
  shape.text_dim = 5;
  shape.num_states = 3;
  shape.part_width = 4;
  shape.heads = 2;
  shape.layers = 2;
  shape.ff_width = 8;
  TaacoNetwork<double> network;
  network.Init(shape, rng);
  const Mat texts = RandomMatrix(4, 5, rng);
  const NetworkBatch<double> batch = SmallBatch(&texts);
  const double lambda = 20.0;
  const LossBreakdown loss =
      network.ForwardBackward(batch, lambda, 0.0, nullptr);
  EXPECT_GT(loss.classification, 0);
  EXPECT_GT(loss.explanation, 0);
  ExpectParamGradients(network.Params(),
                       [&] { return network.Loss(batch, lambda).total; });
}

TEST(GradientCheck, ThreeLayerNetwork) {
  Rng rng(9);
  NetworkShape shape;
  shape.text_dim = 5;
  shape.num_states = 3;
  shape.part_width = 4;
  shape.layers = 3;
  shape.ff_width = 6;
  TaacoNetwork<double> network;
  network.Init(shape, rng);
  const Mat texts = RandomMatrix(4, 5, rng);
  const NetworkBatch<double> batch = SmallBatch(&texts);
  network.ForwardBackward(batch, 5.0, 0.0, nullptr);
  ExpectParamGradients(network.Params(),
                       [&] { return network.Loss(batch, 5.0).total; });
}

}  // namespace
}  // namespace taaco::nn
