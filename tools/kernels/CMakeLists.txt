add_executable(taaco-kernels main.cc)
target_link_libraries(taaco-kernels PRIVATE taaco_kernels absl::flags absl::flags_parse)
