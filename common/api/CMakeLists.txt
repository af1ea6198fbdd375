# Conversions between the taaco.v1 wire types and the core library.
add_library(taaco_api STATIC grpc_status.cc proto_conversion.cc request_validation.cc)
target_include_directories(taaco_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_api PUBLIC taaco_proto taaco_core)
