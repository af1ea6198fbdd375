# The model's hot loops, one table per CPU level, chosen at run time
# (kernels.h). Each kernels_<level>.cc compiles its own functions for its
# instructions with a target pragma; the rest of the build stays portable.
add_library(taaco_kernels STATIC
  cpu_features.cc
  half_float.cc
  kernels.cc
  kernels_amx.cc
  kernels_avx2.cc
  kernels_avx512.cc
  kernels_portable.cc
  packed_weights.cc
  tile_weights.cc)
target_include_directories(taaco_kernels PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_kernels PUBLIC
  taaco_util absl::status absl::statusor absl::strings)
