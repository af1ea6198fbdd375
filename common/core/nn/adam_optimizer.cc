#include "common/core/nn/adam_optimizer.h"

#include <cmath>

namespace taaco::nn {

template <typename T>
AdamOptimizer<T>::AdamOptimizer(std::vector<Param<T>*> params,
                                double learning_rate)
    : params_(std::move(params)), learning_rate_(learning_rate) {
  for (Param<T>* param : params_) {
    first_moment_.push_back(
        Matrix<T>::Zero(param->value.rows(), param->value.cols()));
    second_moment_.push_back(
        Matrix<T>::Zero(param->value.rows(), param->value.cols()));
  }
}

template <typename T>
void AdamOptimizer<T>::ZeroGrad() {
  for (Param<T>* param : params_) param->ZeroGrad();
}

template <typename T>
void AdamOptimizer<T>::Step() {
  constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEps = 1e-8;
  ++steps_;
  const double correction1 = 1.0 - std::pow(kBeta1, double(steps_));
  const double correction2 = 1.0 - std::pow(kBeta2, double(steps_));
  const T step_size = static_cast<T>(learning_rate_ / correction1);
  const T inv_sqrt_correction2 = static_cast<T>(1.0 / std::sqrt(correction2));
  for (size_t i = 0; i < params_.size(); ++i) {
    Param<T>& param = *params_[i];
    first_moment_[i] =
        T(kBeta1) * first_moment_[i] + T(1 - kBeta1) * param.grad;
    second_moment_[i].array() = T(kBeta2) * second_moment_[i].array() +
                                T(1 - kBeta2) * param.grad.array().square();
    param.value.array() -=
        step_size * first_moment_[i].array() /
        (second_moment_[i].array().sqrt() * inv_sqrt_correction2 + T(kEps));
    if (anchor_strength_ > 0 && i < anchor_.size()) {
      param.value -=
          T(learning_rate_ * anchor_strength_) * (param.value - anchor_[i]);
    }
    param.ZeroGrad();
  }
}

template class AdamOptimizer<float>;
template class AdamOptimizer<double>;

}  // namespace taaco::nn
