# Hosting of gRPC services: reflection, health, signals. Depends on gRPC, so
# the core model library must never link it.
add_library(taaco_server STATIC
  caller_identity.cc
  client_channel.cc
  grpc_executor.cc
  service_host.cc
  termination_signal.cc)
target_include_directories(taaco_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_server PUBLIC
  taaco_kernels taaco_util gRPC::grpc++ gRPC::grpc++_reflection Threads::Threads
  absl::flags absl::status absl::statusor absl::strings)
