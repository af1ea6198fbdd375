add_executable(taaco-demo main.cc)
target_include_directories(taaco-demo PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco-demo PRIVATE
  taaco_api taaco_core taaco_client taaco_util taaco_proto grpc_standard_proto absl::flags absl::flags_parse)
