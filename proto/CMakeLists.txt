# Generates C++ messages and gRPC stubs for proto/taaco/v1, the messages
# of proto/taaco/storage (formats stored in the databases), and for the
# standard health and reflection protos that tests use as clients. The
# stubs' gMock classes (<name>_mock.grpc.pb.h) are for tests of handlers
# that call other services.
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(GRPC_STANDARD_PROTO_DIR /usr/share/grpc-proto)

# taaco_generate(<target> <proto root> <proto files relative to root>...)
function(taaco_generate target root)
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
  set(srcs)
  foreach(rel ${ARGN})
    string(REGEX REPLACE "\\.proto$" "" stem ${rel})
    set(generated
        ${out_dir}/${stem}.pb.cc ${out_dir}/${stem}.pb.h
        ${out_dir}/${stem}.grpc.pb.cc ${out_dir}/${stem}.grpc.pb.h
        ${out_dir}/${stem}_mock.grpc.pb.h)
    add_custom_command(
      OUTPUT ${generated}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${out_dir}
      COMMAND protobuf::protoc
        --proto_path=${root}
        --cpp_out=${out_dir}
        --grpc_out=generate_mock_code=true:${out_dir}
        --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
        ${root}/${rel}
      DEPENDS ${root}/${rel} protobuf::protoc
      COMMENT "protoc ${rel}")
    list(APPEND srcs ${out_dir}/${stem}.pb.cc ${out_dir}/${stem}.grpc.pb.cc)
  endforeach()
  add_library(${target} STATIC ${srcs})
  target_include_directories(${target} PUBLIC ${out_dir})
  target_link_libraries(${target} PUBLIC protobuf::libprotobuf gRPC::grpc++)
  # Generated code is not ours to warn about.
  target_compile_options(${target} PRIVATE -w)
endfunction()

taaco_generate(taaco_proto ${CMAKE_CURRENT_SOURCE_DIR}
  taaco/v1/common.proto
  taaco/v1/concept_scoring.proto
  taaco/v1/personalization.proto
  taaco/v1/feedback_ingest.proto
  taaco/storage/decision_group.proto)

taaco_generate(grpc_standard_proto ${GRPC_STANDARD_PROTO_DIR}
  grpc/health/v1/health.proto
  grpc/reflection/v1alpha/reflection.proto)
