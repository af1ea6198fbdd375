#ifndef TAACO_COMMON_CORE_KERNELS_HALF_FLOAT_H_
#define TAACO_COMMON_CORE_KERNELS_HALF_FLOAT_H_

#include <cstdint>

namespace taaco::kernels {

// IEEE half floats (11 significant bits) and bfloat16 (8), as the CPU's
// conversion instructions compute them: round to nearest even, overflow to
// infinity, NaN stays NaN. The kernels' vector conversions are held to
// these by the tests.
uint16_t FloatToHalf(float value);
float HalfToFloat(uint16_t half);
uint16_t FloatToBfloat16(float value);
float Bfloat16ToFloat(uint16_t value);

}  // namespace taaco::kernels

#endif  // TAACO_COMMON_CORE_KERNELS_HALF_FLOAT_H_
