#ifndef TAACO_COMMON_CORE_NN_NN_TENSOR_H_
#define TAACO_COMMON_CORE_NN_NN_TENSOR_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "Eigen/Core"

namespace taaco::nn {

// Token-major matrices: one row per token. Row-major so that a sample's
// tokens are one contiguous block.
template <typename T>
using Matrix =
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using RowVector = Eigen::Matrix<T, 1, Eigen::Dynamic>;

using Rng = std::mt19937_64;

// A trainable tensor and its accumulated gradient.
template <typename T>
struct Param {
  std::string name;
  Matrix<T> value;
  Matrix<T> grad;

  void Resize(int rows, int cols) {
    value.setZero(rows, cols);
    grad.setZero(rows, cols);
  }
  void ZeroGrad() { grad.setZero(); }
  // Uniform in [-bound, bound].
  void InitUniform(T bound, Rng& rng) {
    std::uniform_real_distribution<double> dist(-double(bound), double(bound));
    for (Eigen::Index i = 0; i < value.size(); ++i) {
      value.data()[i] = static_cast<T>(dist(rng));
    }
  }
  void InitNormal(T stddev, Rng& rng) {
    std::normal_distribution<double> dist(0.0, double(stddev));
    for (Eigen::Index i = 0; i < value.size(); ++i) {
      value.data()[i] = static_cast<T>(dist(rng));
    }
  }
};

// Inverted dropout mask: entries are 0, or the inverse of the keep rate.
// A mask takes one draw of `rng`, which seeds a SplitMix64 counter stream
// (Steele, Lea and Flood, 2014): each of its 64-bit outputs decides four
// entries by 16-bit slices, and being a function of the counter alone it
// compiles to a tight loop on any CPU. Masks have tens of thousands of
// entries per batch, so this matters to training time; the rate is
// honoured to 1/65536.
template <typename T>
Matrix<T> DropoutMask(int rows, int cols, double rate, Rng& rng) {
  Matrix<T> mask(rows, cols);
  const uint64_t keep_below = std::clamp<uint64_t>(
      static_cast<uint64_t>(std::llround((1.0 - rate) * 65536.0)), 1, 65536);
  const T keep_scale = static_cast<T>(65536.0 / double(keep_below));
  // An entry is keep_scale's bits, or all of them cleared: integer work
  // only. Which entries drop is random, so a branch would be mispredicted
  // a third of the time, and a conversion of the comparison to T would
  // chain every entry to the previous one through its register.
  using Bits = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;
  static_assert(sizeof(Bits) == sizeof(T));
  Bits scale_bits;
  std::memcpy(&scale_bits, &keep_scale, sizeof(T));
  const uint64_t seed = rng();
  T* out = mask.data();
  const Eigen::Index size = mask.size();
  for (Eigen::Index group = 0; group * 4 < size; ++group) {
    uint64_t z = seed + static_cast<uint64_t>(group + 1) * 0x9e3779b97f4a7c15u;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    z ^= z >> 31;
    const Eigen::Index end = std::min<Eigen::Index>(size, group * 4 + 4);
    for (Eigen::Index i = group * 4; i < end; ++i) {
      const Bits value =
          scale_bits & (Bits(0) - static_cast<Bits>((z & 0xffff) < keep_below));
      std::memcpy(out + i, &value, sizeof(T));
      z >>= 16;
    }
  }
  return mask;
}

}  // namespace taaco::nn

#endif  // TAACO_COMMON_CORE_NN_NN_TENSOR_H_
