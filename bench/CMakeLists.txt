add_executable(model_benchmark model_benchmark.cc)
target_include_directories(model_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(model_benchmark PRIVATE taaco_core benchmark::benchmark)

add_executable(concept_scoring_benchmark concept_scoring_benchmark.cc)
target_include_directories(concept_scoring_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(concept_scoring_benchmark PRIVATE
  concept_scoring_service taaco_server taaco_testing benchmark::benchmark)

add_executable(taaco-load load_test.cc)
target_include_directories(taaco-load PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco-load PRIVATE
  personalization_service taaco_testing taaco_api taaco_core taaco_util absl::flags absl::flags_parse
  absl::str_format)
add_dependencies(taaco-load taaco-concept-scoring taaco-personalization taaco-feedback-ingest)

add_executable(allocator_benchmark allocator_benchmark.cc)
target_include_directories(allocator_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(allocator_benchmark PRIVATE
  taaco_core taaco_util absl::flags absl::flags_parse)

add_executable(feedback_engine_benchmark feedback_engine_benchmark.cc)
target_include_directories(feedback_engine_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(feedback_engine_benchmark PRIVATE
  taaco_testing taaco_proto absl::flags absl::flags_parse)
add_dependencies(feedback_engine_benchmark taaco-feedback-ingest)

add_executable(predict_replicas_benchmark predict_replicas_benchmark.cc)
target_include_directories(predict_replicas_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(predict_replicas_benchmark PRIVATE
  taaco_stack_test_support taaco_testing taaco_proto absl::flags absl::flags_parse)
add_dependencies(predict_replicas_benchmark
  taaco-concept-scoring taaco-personalization taaco-feedback-ingest)

add_executable(decision_journal_benchmark decision_journal_benchmark.cc)
target_include_directories(decision_journal_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(decision_journal_benchmark PRIVATE
  personalization_service benchmark::benchmark)
