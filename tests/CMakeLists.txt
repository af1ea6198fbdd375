include(GoogleTest)

# taaco_test(<name> SOURCES <sources...> LIBS <libs...> [LABELS <labels...>]
#            [FIXTURES <ctest fixtures the tests require>]
#            [NEEDS_STACK] [NEEDS <binaries...>])
# NEEDS_STACK: the test starts the three service binaries (TaacoStack and
# the like), which are then built with it; NEEDS names other binaries it
# starts.
# Label "kernels": tests of the model's arithmetic, which .ci/run repeats at
# every kernel level the CPU supports (TAACO_KERNELS). Label "threads":
# tests that run several threads (in the test or in the service binaries
# they start), which .ci/run runs under ThreadSanitizer.
#
# Target taaco_threads_tests builds only what the ThreadSanitizer run needs:
# the tests labelled "threads" and the binaries they start.
add_custom_target(taaco_threads_tests)
add_dependencies(taaco_threads_tests taaco-admin taaco-concept-scoring
  taaco-feedback-ingest taaco-grpc-call taaco-health-probe
  taaco-personalization)
function(taaco_test name)
  cmake_parse_arguments(ARG "NEEDS_STACK" ""
    "SOURCES;LIBS;LABELS;FIXTURES;NEEDS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  if(ARG_NEEDS_STACK)
    add_dependencies(${name} taaco-concept-scoring taaco-personalization
      taaco-feedback-ingest)
  endif()
  if(ARG_NEEDS)
    add_dependencies(${name} ${ARG_NEEDS})
  endif()
  if("threads" IN_LIST ARG_LABELS)
    add_dependencies(taaco_threads_tests ${name})
  endif()
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  # A test that skips (e.g. for a CPU feature this machine lacks) is
  # reported as skipped, not as passed.
  # An empty property value would shift the ones after it.
  set(fixtures)
  if(ARG_FIXTURES)
    set(fixtures FIXTURES_REQUIRED "${ARG_FIXTURES}")
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin"
      SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
      LABELS "${ARG_LABELS}"
      ${fixtures}
    DISCOVERY_TIMEOUT 60)
endfunction()

taaco_test(gradient_check_test SOURCES core/nn/gradient_check_test.cc LIBS taaco_core
  LABELS kernels)
taaco_test(cpu_features_test SOURCES core/kernels/cpu_features_test.cc
  LIBS taaco_kernels LABELS kernels)
taaco_test(half_float_test SOURCES core/kernels/half_float_test.cc
  LIBS taaco_kernels LABELS kernels)
taaco_test(kernels_test SOURCES core/kernels/kernels_test.cc LIBS taaco_kernels
  LABELS kernels)
taaco_test(tile_weights_test SOURCES core/kernels/tile_weights_test.cc
  LIBS taaco_kernels LABELS kernels)
taaco_test(state_variable_index_test SOURCES core/domain/state_variable_index_test.cc
  LIBS taaco_core)
taaco_test(score_estimator_test SOURCES core/domain/score_estimator_test.cc
  LIBS taaco_core GTest::gmock)
add_library(taaco_test_support STATIC core/synthetic_user.cc)
target_include_directories(taaco_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_test_support PUBLIC taaco_core)
add_library(taaco_in_process_services STATIC services/in_process_services.cc)
target_include_directories(taaco_in_process_services PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_in_process_services PUBLIC
  concept_scoring_service feedback_ingest_service personalization_service
  taaco_server taaco_testing)
add_library(taaco_stack_test_support STATIC services/stack_test_support.cc)
target_include_directories(taaco_stack_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_stack_test_support PUBLIC
  taaco_testing taaco_proto taaco_client taaco_util grpc_standard_proto
  GTest::gtest CURL::libcurl)

taaco_test(trained_model_test SOURCES core/model/trained_model_test.cc
  LIBS taaco_core taaco_test_support LABELS kernels)
taaco_test(promotion_check_test SOURCES core/model/promotion_check_test.cc
  LIBS taaco_core taaco_test_support)
taaco_test(question_ranking_test SOURCES core/model/question_ranking_test.cc
  LIBS taaco_core)
taaco_test(datapoint_expansion_test SOURCES core/domain/datapoint_expansion_test.cc LIBS taaco_core)
taaco_test(model_blob_test SOURCES core/model/model_blob_test.cc LIBS taaco_core)
taaco_test(warm_start_test SOURCES core/model/warm_start_test.cc
  LIBS taaco_core taaco_test_support LABELS kernels)
taaco_test(sqlite_database_test SOURCES storage/sqlite_database_test.cc
  LIBS taaco_storage taaco_testing)
taaco_test(sql_database_test SOURCES storage/sql_database_test.cc
  LIBS taaco_storage taaco_testing)
taaco_test(audit_log_test SOURCES audit/audit_log_test.cc
  LIBS taaco_audit taaco_testing)
taaco_test(bounded_batch_writer_test SOURCES util/bounded_batch_writer_test.cc
  LIBS taaco_util LABELS threads)
taaco_test(decision_journal_test
  SOURCES services/personalization/decision_journal_test.cc
  LIBS personalization_service taaco_testing LABELS threads)
taaco_test(training_queue_test SOURCES services/personalization/training_queue_test.cc
  LIBS personalization_service LABELS threads)
taaco_test(model_registry_test SOURCES services/personalization/model_registry_test.cc
  LIBS personalization_service taaco_test_support taaco_testing LABELS threads)
taaco_test(feedback_validation_test
  SOURCES services/feedback_ingest/feedback_validation_test.cc
  LIBS feedback_ingest_service)

taaco_test(service_binaries_test SOURCES services/service_binaries_test.cc
  LIBS taaco_stack_test_support taaco_testing taaco_proto taaco_kernels grpc_standard_proto reflection_client
  LABELS threads NEEDS_STACK NEEDS taaco-grpc-call)
taaco_test(proto_round_trip_test SOURCES services/proto_round_trip_test.cc
  LIBS taaco_proto)

taaco_test(score_calibration_test SOURCES tools/score_calibration_test.cc
  LIBS taaco_eval)
taaco_test(evaluation_split_test SOURCES tools/evaluation_split_test.cc
  LIBS taaco_eval)
# Accuracy on the dataset: full-size trainings, left out of sanitizer runs.
taaco_test(eval_quick_test SOURCES tools/eval_quick_test.cc
  LIBS nlohmann_json::nlohmann_json LABELS accuracy NEEDS taaco-eval)

taaco_test(concept_scoring_test SOURCES services/concept_scoring/concept_scoring_test.cc
  LIBS concept_scoring_service taaco_server taaco_testing GTest::gmock
  LABELS threads)

taaco_test(score_cache_test SOURCES services/concept_scoring/score_cache_test.cc
  LIBS concept_scoring_service taaco_testing LABELS threads)

taaco_test(concept_ids_test SOURCES services/personalization/concept_ids_test.cc
  LIBS personalization_service LABELS threads)

taaco_test(score_fetcher_test SOURCES services/personalization/score_fetcher_test.cc
  LIBS personalization_service taaco_testing taaco_test_support LABELS threads)

taaco_test(feedback_store_test SOURCES services/feedback_ingest/feedback_store_test.cc
  LIBS feedback_ingest_service taaco_storage taaco_testing LABELS threads)

taaco_test(access_matrix_test SOURCES services/access_matrix_test.cc
  LIBS taaco_stack_test_support taaco_auth grpc_standard_proto
  reflection_client LABELS threads NEEDS_STACK)
target_compile_definitions(access_matrix_test PRIVATE
  TAACO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

taaco_test(persona_accuracy_test SOURCES services/persona_accuracy_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)

taaco_test(decision_correction_test
  SOURCES services/decision_correction_test.cc
  LIBS taaco_stack_test_support LABELS threads NEEDS_STACK)
taaco_test(user_deletion_test SOURCES services/user_deletion_test.cc
  LIBS taaco_stack_test_support LABELS threads NEEDS_STACK)

taaco_test(population_prior_test SOURCES services/population_prior_test.cc
  LIBS taaco_stack_test_support personalization_service
  LABELS threads NEEDS_STACK)

taaco_test(feedback_replicas_test SOURCES services/feedback_replicas_test.cc
  LIBS taaco_stack_test_support)

taaco_test(persona_correction_test SOURCES services/persona_correction_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)
taaco_test(model_promotion_test SOURCES services/model_promotion_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)
taaco_test(model_rollback_test SOURCES services/model_rollback_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)
taaco_test(decision_replicas_test SOURCES services/decision_replicas_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)
taaco_test(replicas_end_to_end_test SOURCES services/replicas_end_to_end_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)

taaco_test(metrics_test SOURCES services/metrics_test.cc
  LIBS taaco_stack_test_support CURL::libcurl nlohmann_json::nlohmann_json
  LABELS threads NEEDS_STACK)

taaco_test(end_to_end_test SOURCES services/end_to_end_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core GTest::gmock
  LABELS threads NEEDS_STACK NEEDS taaco-grpc-call)

# docker-compose.yml and the Dockerfile, validated without a Docker engine.
add_test(NAME deploy_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_deploy.py)
set_tests_properties(deploy_config_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin")

add_test(NAME monitoring_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_monitoring.py)

add_test(NAME k8s_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_k8s.py)
set_tests_properties(k8s_config_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin")

# The flag tables of docs/reference.md are the binaries' own flags.
add_test(NAME flag_tables_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/flag-tables --check
    ${PROJECT_SOURCE_DIR}/docs/reference.md)
set_tests_properties(flag_tables_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin")

taaco_test(llm_fewshot_test SOURCES tools/llm_fewshot_test.cc
  LIBS taaco_eval taaco_testing LABELS threads)

taaco_test(request_validation_test SOURCES api/request_validation_test.cc
  LIBS taaco_api)

taaco_test(llm_hardening_test SOURCES services/concept_scoring/llm_hardening_test.cc
  LIBS concept_scoring_service taaco_server taaco_testing LABELS threads)
taaco_test(printable_excerpt_test SOURCES util/printable_excerpt_test.cc
  LIBS taaco_util)

taaco_test(hostile_input_test SOURCES services/hostile_input_test.cc
  LIBS taaco_stack_test_support taaco_api personalization_service
  grpc_standard_proto SQLite::SQLite3 LABELS threads NEEDS_STACK)

# Time and memory bounds, meaningless under a sanitizer: .ci/run's
# sanitizer stages leave the label out.
taaco_test(resource_bounds_test SOURCES services/resource_bounds_test.cc
  LIBS taaco_stack_test_support LABELS resources NEEDS_STACK)

taaco_test(retrain_scheduler_test SOURCES services/feedback_ingest/retrain_scheduler_test.cc
  LIBS feedback_ingest_service LABELS threads)

taaco_test(concurrency_stress_test SOURCES services/concurrency_stress_test.cc
  LIBS taaco_in_process_services LABELS threads)

taaco_test(token_verifier_test SOURCES auth/token_verifier_test.cc LIBS taaco_auth)
taaco_test(access_policy_test SOURCES auth/access_policy_test.cc
  LIBS taaco_auth taaco_proto)
taaco_test(watched_file_test SOURCES util/watched_file_test.cc LIBS taaco_util)

# Trains the population prior on two whole personas: label accuracy, like
# the other full-size trainings (the sanitizer runs leave them out).
taaco_test(unseen_wording_test SOURCES services/unseen_wording_test.cc
  LIBS taaco_stack_test_support taaco_util LABELS accuracy NEEDS_STACK)

taaco_test(metrics_endpoint_test SOURCES metrics/metrics_endpoint_test.cc
  LIBS taaco_metrics LABELS threads)

taaco_test(storage_health_test SOURCES services/storage_health_test.cc
  LIBS taaco_stack_test_support taaco_testing grpc_standard_proto NEEDS_STACK)

taaco_test(user_pseudonym_test SOURCES util/user_pseudonym_test.cc
  LIBS taaco_util)
taaco_test(structured_log_test SOURCES util/structured_log_test.cc
  LIBS taaco_util nlohmann_json::nlohmann_json)

taaco_test(idle_connections_test SOURCES services/idle_connections_test.cc
  LIBS taaco_stack_test_support OpenSSL::SSL LABELS resources NEEDS_STACK)

taaco_test(malformed_request_test SOURCES services/malformed_request_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)

# Minutes of steady traffic: `scripts/test --soak` runs it, the plain test
# run leaves it out.
taaco_test(soak_test SOURCES services/soak_test.cc
  LIBS taaco_stack_test_support LABELS soak NEEDS_STACK)

taaco_test(suggest_questions_test
  SOURCES services/personalization/suggest_questions_test.cc
  LIBS taaco_in_process_services LABELS threads)
# The caregiver app's own code: cpp-httplib's threads are Debian's
# uninstrumented library, so these stay out of the ThreadSanitizer stage
# (which would build the app for them) and run under ASan and release.
taaco_test(web_server_test SOURCES services/caregiver_web/web_server_test.cc
  LIBS caregiver_web taaco_stack_test_support nlohmann_json::nlohmann_json)
taaco_test(caregiver_api_test
  SOURCES services/caregiver_web/caregiver_api_test.cc
  LIBS caregiver_web taaco_in_process_services nlohmann_json::nlohmann_json)

# The caregiver app in Debian's chromium (label browser), driven by
# playwright-core from npm (pinned in tests/browser/package-lock.json),
# which the fixture browser_deps installs into the build folder.
add_test(NAME browser_deps
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/browser-deps
    ${PROJECT_BINARY_DIR}/browser-deps)
set_tests_properties(browser_deps PROPERTIES
  FIXTURES_SETUP browser_deps LABELS browser)
taaco_test(caregiver_app_test SOURCES browser/caregiver_app_test.cc
  LIBS taaco_stack_test_support nlohmann_json::nlohmann_json
  LABELS browser FIXTURES browser_deps NEEDS_STACK
  NEEDS taaco-caregiver-web taaco-admin)
target_compile_definitions(caregiver_app_test PRIVATE
  TAACO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TAACO_BINARY_DIR="${PROJECT_BINARY_DIR}")
