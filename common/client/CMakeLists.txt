# The clients' side of the services' security: channels with TLS, client
# certificates and bearer tokens, and the flags that configure them. Tools
# link this, not taaco_server, so that they load no server-side gRPC
# library (gRPC's reflection library registers the same descriptors a
# reflection client brings).
add_library(taaco_client STATIC
  bearer_token_credentials.cc
  channel_security.cc
  client_tls_flags.cc
  pem_file.cc
  service_client_flags.cc
  tool_client_flags.cc)
target_include_directories(taaco_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_client PUBLIC
  taaco_util gRPC::grpc++ absl::flags absl::status absl::statusor
  absl::strings absl::synchronization)
