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
# LLVM's linker links a test or binary in a quarter to two fifths of the
# time GNU ld takes; builds without it (the Docker image) link with the
# default.
find_program(TAACO_LLD ld.lld)
if(TAACO_LLD)
  add_link_options(-fuse-ld=lld)
endif()

# Sanitizer builds (scripts/test --sanitize=..., scripts/fuzz), with clang.
set(TAACO_SANITIZE "" CACHE STRING
    "Sanitizers for every target: address,undefined or thread (empty: none)")
option(TAACO_FUZZ "Build the libFuzzer targets of tests/fuzz" OFF)
if(TAACO_SANITIZE)
  if(TAACO_SANITIZE MATCHES "thread")
    # ThreadSanitizer's suppressions (tests/sanitizers/tsan.supp) name
    # functions with their namespaces, which inlined frames only have with
    # full debug information.
    set(sanitizer_debug_info -g)
  else()
    # Line tables are all these reports need; full debug information would
    # double the objects and the link time.
    set(sanitizer_debug_info -gline-tables-only)
  endif()
  add_compile_options(-fsanitize=${TAACO_SANITIZE} -fno-omit-frame-pointer
                      ${sanitizer_debug_info})
  add_link_options(-fsanitize=${TAACO_SANITIZE})
  if(TAACO_SANITIZE MATCHES "undefined")
    # A report ends the run, so that a test or fuzzer cannot pass over it.
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
if(TAACO_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(TAACO_SANITIZE MATCHES "thread")
  # Tells TSan how Debian's uninstrumented Abseil synchronizes (see the
  # file): every binary's calls to these go through the bridge.
  set(TAACO_ABSL_WRAPPED
      _ZN4absl7debian35Mutex4LockEv
      _ZN4absl7debian35Mutex6UnlockEv
      _ZN4absl7debian35Mutex10ReaderLockEv
      _ZN4absl7debian35Mutex12ReaderUnlockEv
      _ZN4absl7debian35Mutex5AwaitERKNS0_9ConditionE
      _ZN4absl7debian35Mutex16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE
      _ZN4absl7debian312Notification6NotifyEv
      _ZNK4absl7debian312Notification19WaitForNotificationEv
      _ZNK4absl7debian312Notification30WaitForNotificationWithTimeoutENS0_8DurationE)
  foreach(symbol ${TAACO_ABSL_WRAPPED})
    add_link_options(-Wl,--wrap=${symbol})
  endforeach()
endif()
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
find_package(OpenSSL REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(PostgreSQL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(JWT REQUIRED IMPORTED_TARGET libjwt)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
# Snowball's stemmers (libstemmer-dev) ship no CMake or pkg-config files.
find_path(STEMMER_INCLUDE_DIR libstemmer.h REQUIRED)
find_library(STEMMER_LIBRARY stemmer REQUIRED)
add_library(Snowball::stemmer UNKNOWN IMPORTED)
set_target_properties(Snowball::stemmer PROPERTIES
  IMPORTED_LOCATION ${STEMMER_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${STEMMER_INCLUDE_DIR})
# WordNet's C library (wordnet-dev) neither. Linked statically: only
# taaco-eval's --unseen_estimator=wordnet and the tests read the database,
# so the services' images need neither the library nor its 28 MB of data.
find_path(WORDNET_INCLUDE_DIR wn.h REQUIRED)
find_library(WORDNET_LIBRARY NAMES libwordnet.a wordnet REQUIRED)
add_library(WordNet::wordnet UNKNOWN IMPORTED)
set_target_properties(WordNet::wordnet PROPERTIES
  IMPORTED_LOCATION ${WORDNET_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${WORDNET_INCLUDE_DIR})
if(TAACO_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
endif()
if(TAACO_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

if(TAACO_SANITIZE MATCHES "thread")
  # Shared: the wrappers must be there even where only a shared library
  # (gRPC, Abseil) refers to what they wrap, and once per binary.
  add_library(taaco_tsan_bridge SHARED tests/sanitizers/abseil_tsan_bridge.cc)
  target_link_libraries(taaco_tsan_bridge PUBLIC absl::synchronization)
  link_libraries(taaco_tsan_bridge)
endif()

add_subdirectory(proto)
# Much of the compile time of a source that speaks gRPC is the same
# headers (the standard library, Abseil, protobuf, gRPC and the API's
# generated code): compiled once, here, and reused by every library and
# binary that includes them (taaco_reuse_grpc_headers below). The model's
# core and the utilities do not include gRPC and do not get it this way
# either.
add_library(taaco_grpc_headers STATIC common/precompiled_headers.cc)
target_link_libraries(taaco_grpc_headers PUBLIC taaco_proto gRPC::grpc++
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  Threads::Threads)
target_precompile_headers(taaco_grpc_headers PRIVATE
  <algorithm> <atomic> <chrono> <cstdint> <functional> <map> <memory>
  <optional> <string> <utility> <vector>
  <absl/status/status.h> <absl/status/statusor.h> <absl/strings/str_cat.h>
  <absl/synchronization/mutex.h> <absl/time/time.h> <grpcpp/grpcpp.h>
  <taaco/v1/concept_scoring.grpc.pb.h> <taaco/v1/feedback_ingest.grpc.pb.h>
  <taaco/v1/personalization.grpc.pb.h>)
function(taaco_reuse_grpc_headers)
  foreach(target ${ARGN})
    # -pthread, as gRPC's and Abseil's targets give the headers' target.
    target_compile_options(${target} PRIVATE -pthread)
    target_precompile_headers(${target} REUSE_FROM taaco_grpc_headers)
  endforeach()
endfunction()
add_subdirectory(common)
add_subdirectory(services)
add_subdirectory(tools)
taaco_reuse_grpc_headers(taaco_api taaco_client taaco_metrics taaco_server
  concept_scoring_service feedback_ingest_service personalization_service
  taaco-concept-scoring taaco-feedback-ingest taaco-personalization
  taaco-admin reflection_client taaco-grpc-call taaco-health-probe taaco-demo)
if(TAACO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(TAACO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TAACO_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
