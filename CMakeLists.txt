cmake_minimum_required(VERSION 3.25)
project(taaco VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The model's kernels are Eigen; vector instructions of the build machine
# matter for them. Container builds turn this off for portable binaries.
option(TAACO_NATIVE "Optimize for the build machine's CPU" ON)
if(TAACO_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra)

find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(CURL REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(GTest CONFIG REQUIRED)
find_package(benchmark CONFIG REQUIRED)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

enable_testing()

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(services)
add_subdirectory(tools)
add_subdirectory(bench)
add_subdirectory(tests)
