add_subdirectory(eval)
add_subdirectory(demo)
add_subdirectory(grpc_call)
add_subdirectory(health_probe)
