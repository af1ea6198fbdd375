# Identities: ES256 JWTs (libjwt, OpenSSL), the role matrix. No gRPC: the
# server glue is in common/server.
add_library(taaco_auth STATIC
  access_policy.cc
  bearer_header.cc
  principal.cc
  revocation_list.cc
  token_inspection.cc
  token_issuer.cc
  token_verifier.cc)
target_include_directories(taaco_auth PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_auth PUBLIC
  taaco_util PkgConfig::JWT OpenSSL::Crypto nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_set)
