#include "common/core/linear.h"

#include <cmath>

namespace taaco::nn {

template <typename T>
void Linear<T>::Init(const std::string& name, int in, int out, Rng& rng) {
  weight_.name = name + ".weight";
  bias_.name = name + ".bias";
  weight_.Resize(out, in);
  bias_.Resize(1, out);
  const T bound = static_cast<T>(1.0 / std::sqrt(double(in)));
  weight_.InitUniform(bound, rng);
  bias_.InitUniform(bound, rng);
}

template <typename T>
void Linear<T>::InitXavier(const std::string& name, int in, int out, Rng& rng) {
  weight_.name = name + ".weight";
  bias_.name = name + ".bias";
  weight_.Resize(out, in);
  bias_.Resize(1, out);
  weight_.InitUniform(static_cast<T>(std::sqrt(6.0 / (in + out))), rng);
}

template <typename T>
void Linear<T>::Forward(const Matrix<T>& x, Matrix<T>& y) const {
  y.noalias() = x * weight_.value.transpose();
  y.rowwise() += bias_.value.row(0);
}

template <typename T>
void Linear<T>::Backward(const Matrix<T>& x, const Matrix<T>& dy,
                         Matrix<T>* dx) {
  weight_.grad.noalias() += dy.transpose() * x;
  bias_.grad.row(0) += dy.colwise().sum();
  if (dx != nullptr) dx->noalias() = dy * weight_.value;
}

template class Linear<float>;
template class Linear<double>;

}  // namespace taaco::nn
