add_executable(taaco-personalization main.cc)
target_include_directories(taaco-personalization PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco-personalization PRIVATE
  taaco_proto taaco_server taaco_util absl::flags absl::flags_parse)
