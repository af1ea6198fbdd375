cmake_minimum_required(VERSION 3.25)
project(taaco VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Binaries are portable: the model's kernels pick the CPU's fastest
# instructions at run time (common/core/kernels). TAACO_NATIVE compiles the
# rest for the build machine too; nothing depends on it.
option(TAACO_NATIVE "Compile everything for the build machine's CPU" OFF)
if(TAACO_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra)
# The Docker image builds neither, so it needs neither GoogleTest nor
# Google Benchmark.
option(TAACO_BUILD_TESTS "Build the tests" ON)
option(TAACO_BUILD_BENCHMARKS "Build the benchmarks and the load tool" ON)

find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(CURL REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
if(TAACO_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
endif()
if(TAACO_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(services)
add_subdirectory(tools)
if(TAACO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(TAACO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
