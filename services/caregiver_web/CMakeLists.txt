# The caregiver web app: its page, script and style compiled in, and a JSON
# API forwarded to personalization and feedback-ingest.
set(CAREGIVER_WEB_ASSETS index.html app.js app.css icon.svg)
set(assets_cc ${CMAKE_CURRENT_BINARY_DIR}/static_assets.cc)
list(TRANSFORM CAREGIVER_WEB_ASSETS PREPEND
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/ OUTPUT_VARIABLE asset_files)
add_custom_command(
  OUTPUT ${assets_cc}
  COMMAND ${CMAKE_COMMAND}
    -DASSET_DIR=${CMAKE_CURRENT_SOURCE_DIR}/assets
    "-DASSETS=${CAREGIVER_WEB_ASSETS}"
    -DOUTPUT=${assets_cc}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${asset_files} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the caregiver app's assets"
  VERBATIM)

pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_library(caregiver_web STATIC
  caregiver_api.cc
  web_server.cc
  ${assets_cc})
target_include_directories(caregiver_web PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(caregiver_web PUBLIC
  taaco_auth taaco_proto taaco_util gRPC::grpc++ PkgConfig::HTTPLIB OpenSSL::SSL
  nlohmann_json::nlohmann_json absl::flat_hash_map absl::strings absl::time)

add_executable(taaco-caregiver-web main.cc)
target_link_libraries(taaco-caregiver-web PRIVATE
  caregiver_web taaco_client taaco_server absl::flags absl::flags_parse)
