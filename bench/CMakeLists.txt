add_executable(model_benchmark model_benchmark.cc)
target_include_directories(model_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(model_benchmark PRIVATE taaco_core benchmark::benchmark)
