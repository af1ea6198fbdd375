add_library(taaco_eval STATIC
  evaluation_metrics.cc
  evaluation_report.cc
  evaluation_runner.cc
  llm_fewshot_baseline.cc
  population_prior.cc
  rule_based_baseline.cc
  score_calibration.cc
  sequential_training.cc)
target_include_directories(taaco_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_eval PUBLIC taaco_core taaco_llm taaco_util Threads::Threads)

add_executable(taaco-eval main.cc)
target_link_libraries(taaco-eval PRIVATE taaco_eval absl::flags absl::flags_parse)
