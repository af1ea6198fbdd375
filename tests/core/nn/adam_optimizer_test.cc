// The optimizer's pull towards an anchor (ModelConfig::prior_anchor), on
// a parameter with no gradient, so that the pull alone moves it.
#include "common/core/nn/adam_optimizer.h"

#include "gtest/gtest.h"

namespace taaco::nn {
namespace {

TEST(AdamOptimizerTest, AnAnchorPullsByRateTimesStrengthUntilCleared) {
  Param<double> param;
  param.Resize(2, 3);
  param.value.setConstant(1.0);
  AdamOptimizer<double> optimizer({&param}, 0.1);
  optimizer.set_anchor({Matrix<double>::Constant(2, 3, -1.0)}, 2.0);
  optimizer.Step();
  // Nothing from the gradient; a fifth of the gap of 2 from the anchor.
  for (Eigen::Index i = 0; i < param.value.size(); ++i) {
    EXPECT_NEAR(param.value.data()[i], 0.6, 1e-12);
  }
  optimizer.set_anchor({}, 0);
  optimizer.Step();
  for (Eigen::Index i = 0; i < param.value.size(); ++i) {
    EXPECT_NEAR(param.value.data()[i], 0.6, 1e-12);
  }
}

TEST(AdamOptimizerTest, WithoutAnAnchorAZeroGradientMovesNothing) {
  Param<double> param;
  param.Resize(1, 4);
  param.value.setConstant(0.5);
  AdamOptimizer<double> optimizer({&param}, 0.1);
  optimizer.Step();
  EXPECT_EQ(param.value, Matrix<double>::Constant(1, 4, 0.5));
}

}  // namespace
}  // namespace taaco::nn
