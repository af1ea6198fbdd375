add_executable(taaco-feedback-ingest main.cc)
target_include_directories(taaco-feedback-ingest PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco-feedback-ingest PRIVATE
  taaco_proto taaco_server taaco_util absl::flags absl::flags_parse)
