add_executable(taaco-demo main.cc)
target_link_libraries(taaco-demo PRIVATE
  taaco_proto grpc_standard_proto absl::flags absl::flags_parse)
