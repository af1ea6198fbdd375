#ifndef TAACO_COMMON_CORE_NN_ADAM_OPTIMIZER_H_
#define TAACO_COMMON_CORE_NN_ADAM_OPTIMIZER_H_

#include <vector>

#include "common/core/nn/nn_tensor.h"

namespace taaco::nn {

// Adam with bias correction (PyTorch's defaults: betas 0.9/0.999, eps 1e-8).
template <typename T>
class AdamOptimizer {
 public:
  AdamOptimizer(std::vector<Param<T>*> params, double learning_rate);

  // Applies one update from the accumulated gradients, then zeroes them.
  void Step();
  void ZeroGrad();
  void set_learning_rate(double learning_rate) {
    learning_rate_ = learning_rate;
  }
  // Each step also pulls every parameter towards `anchor` (its values at
  // the start of a fine-tuning), by learning rate x strength of the gap.
  void set_anchor(std::vector<Matrix<T>> anchor, double strength) {
    anchor_ = std::move(anchor);
    anchor_strength_ = strength;
  }

 private:
  std::vector<Param<T>*> params_;
  std::vector<Matrix<T>> first_moment_;
  std::vector<Matrix<T>> second_moment_;
  double learning_rate_;
  std::vector<Matrix<T>> anchor_;
  double anchor_strength_ = 0;
  int64_t steps_ = 0;
};

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_ADAM_OPTIMIZER_H_
