add_executable(taaco-admin main.cc)
target_link_libraries(taaco-admin PRIVATE
  taaco_auth taaco_api taaco_util absl::flags absl::flags_parse
  absl::flags_usage)
