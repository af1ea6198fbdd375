# Hosting of gRPC services: reflection, health, signals, TLS, the token
# check and the role matrix. Depends on gRPC, so the core model library
# must never link it.
add_library(taaco_server STATIC
  audit_interceptor.cc
  audit_listing.cc
  audit_log_flags.cc
  call_authorizer.cc
  caller_identity.cc
  connection_limit.cc
  logged_user_ids_flags.cc
  malformed_request_interceptor.cc
  server_security.cc
  service_host.cc
  service_main.cc
  size_limited_sync_method.cc
  size_limited_unary_handler.cc
  termination_signal.cc
  token_auth_processor.cc)
target_include_directories(taaco_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_server PUBLIC
  taaco_api taaco_audit taaco_auth taaco_client taaco_kernels taaco_metrics taaco_storage taaco_util gRPC::grpc++ gRPC::grpc++_reflection
  Threads::Threads OpenSSL::Crypto
  absl::flags absl::status absl::statusor absl::strings)
