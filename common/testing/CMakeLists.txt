# Test doubles and harnesses shared by tests and benchmarks (never linked
# into services).
add_library(taaco_testing STATIC fake_llm_server.cc postgres_server.cc
  scratch_directory.cc service_process.cc taaco_stack.cc)
target_include_directories(taaco_testing PUBLIC ${PROJECT_SOURCE_DIR})
# The stack runs scripts/dev-certs from the source tree for its credentials.
target_compile_definitions(taaco_testing PRIVATE
  TAACO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(taaco_testing PUBLIC taaco_auth taaco_util PostgreSQL::PostgreSQL
  nlohmann_json::nlohmann_json Threads::Threads
  absl::status absl::statusor absl::strings absl::time absl::synchronization)
