add_library(reflection_client STATIC reflection_client.cc)
target_include_directories(reflection_client PUBLIC ${PROJECT_SOURCE_DIR})
# Only gRPC's own reflection proto: the client learns TAACo's API at run time.
target_link_libraries(reflection_client PUBLIC grpc_standard_proto absl::status absl::statusor
  absl::strings gRPC::grpc++)

add_executable(taaco-grpc-call main.cc)
target_link_libraries(taaco-grpc-call PRIVATE reflection_client taaco_client absl::flags
  absl::flags_parse)
