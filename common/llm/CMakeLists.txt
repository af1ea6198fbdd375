# OpenAI-compatible HTTP clients (libcurl); no gRPC.
add_library(taaco_llm STATIC http_post.cc openai_client.cc)
target_include_directories(taaco_llm PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_llm PUBLIC taaco_util CURL::libcurl nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::time absl::synchronization)
