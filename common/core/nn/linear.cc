#include "common/core/nn/linear.h"

#include <cmath>

#include "common/core/nn/matrix_product.h"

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
  const int rows = static_cast<int>(x.rows());
  y.resize(rows, out());
  MatrixProduct<T>(false, true, rows, out(), in(), T(1), x.data(), in(),
                   weight_.value.data(), in(), T(0), y.data(), out());
  y.rowwise() += bias_.value.row(0);
}

template <typename T>
void Linear<T>::Backward(const Matrix<T>& x, const Matrix<T>& dy,
                         Matrix<T>* dx) {
  const int rows = static_cast<int>(x.rows());
  MatrixProduct<T>(true, false, out(), in(), rows, T(1), dy.data(), out(),
                   x.data(), in(), T(1), weight_.grad.data(), in());
  bias_.grad.row(0) += dy.colwise().sum();
  if (dx != nullptr) {
    dx->resize(rows, in());
    MatrixProduct<T>(false, false, rows, in(), out(), T(1), dy.data(), out(),
                     weight_.value.data(), in(), T(0), dx->data(), in());
  }
}

template class Linear<float>;
template class Linear<double>;

}  // namespace taaco::nn
