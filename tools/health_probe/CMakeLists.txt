add_executable(taaco-health-probe main.cc)
target_link_libraries(taaco-health-probe PRIVATE grpc_standard_proto taaco_client
  CURL::libcurl absl::flags absl::flags_parse)
