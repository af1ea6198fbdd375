include(GoogleTest)

# Coverage instrumentation is for the code the fuzzers reach (the project's
# libraries), not for the tests' own code, which it would only slow down.
get_directory_property(test_compile_options COMPILE_OPTIONS)
list(REMOVE_ITEM test_compile_options -fsanitize=fuzzer-no-link)
set_directory_properties(PROPERTIES COMPILE_OPTIONS "${test_compile_options}")

# taaco_test(<name> SOURCES <sources...> LIBS <libs...> [LABELS <labels...>]
#            [FIXTURES <ctest fixtures the tests require>]
#            [NEEDS_STACK] [NEEDS <binaries...>] [OWN_HEADERS] [LONG]
#            [NOT_UNDER_ASAN])
# NEEDS_STACK: the test starts the three service binaries (TaacoStack and
# the like), which are then built with it; NEEDS names other binaries it
# starts. OWN_HEADERS: the test's compile flags differ from the others'
# (e.g. cpp-httplib's definitions), so it cannot reuse their precompiled
# headers. LONG: some of the test's cases take a minute or more in some
# suite; ctest starts them first, so that none is left running alone at
# the end of a parallel run. NOT_UNDER_ASAN: every case of the test
# repeats, many times over, what smaller cases reach (.ci/run names why),
# so target taaco_asan_tests does not build it.
# Label "kernels": tests of the model's arithmetic, which .ci/run repeats at
# every kernel level the CPU supports (TAACO_KERNELS). Label "threads":
# tests that run several threads (in the test or in the service binaries
# they start), which .ci/run runs under ThreadSanitizer.
#
# Target taaco_threads_tests builds only what the ThreadSanitizer run needs:
# the tests labelled "threads" and the binaries they start. Target
# taaco_asan_tests is the same for the AddressSanitizer run: every test but
# those labelled resources (a sanitizer's own memory and slowness would be
# measured), accuracy (full-size trainings), browser and soak. (Tests take
# one label each: gtest_discover_tests cannot pass a list.)
# Target taaco_tests builds every test and the binaries they or the
# config checks start, and no benchmark (scripts/test).
add_custom_target(taaco_threads_tests)
add_custom_target(taaco_asan_tests)
add_custom_target(taaco_tests)
add_dependencies(taaco_tests taaco-admin taaco-caregiver-web
  taaco-concept-scoring taaco-feedback-ingest taaco-grpc-call
  taaco-health-probe taaco-kernels taaco-personalization)
add_dependencies(taaco_threads_tests taaco-admin taaco-concept-scoring
  taaco-feedback-ingest taaco-grpc-call taaco-health-probe
  taaco-personalization)
# Half of a test's compile time is the same headers (the standard library,
# Abseil, GoogleTest, gRPC and the API's generated code): compiled once,
# here, and reused by every test. Of the project's own headers only the
# generated API is in it, so editing any other rebuilds no more than
# before.
add_library(taaco_test_headers STATIC precompiled_headers.cc)
target_link_libraries(taaco_test_headers PUBLIC taaco_proto gRPC::grpc++
  GTest::gtest GTest::gmock nlohmann_json::nlohmann_json absl::strings
  absl::status absl::time absl::synchronization Threads::Threads)
target_precompile_headers(taaco_test_headers PRIVATE
  <atomic> <chrono> <cmath> <cstdint> <filesystem> <fstream> <functional>
  <map> <memory> <optional> <set> <string> <thread> <utility> <vector>
  <absl/status/status.h> <absl/status/statusor.h> <absl/strings/match.h>
  <absl/strings/str_cat.h> <absl/synchronization/mutex.h>
  <absl/time/clock.h> <absl/time/time.h>
  <gmock/gmock.h> <gtest/gtest.h> <grpcpp/grpcpp.h> <nlohmann/json.hpp>
  <taaco/v1/concept_scoring.grpc.pb.h> <taaco/v1/feedback_ingest.grpc.pb.h>
  <taaco/v1/personalization.grpc.pb.h>)

function(taaco_test name)
  cmake_parse_arguments(ARG "NEEDS_STACK;OWN_HEADERS;LONG;NOT_UNDER_ASAN" ""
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
  set(in_asan_run TRUE)
  if(ARG_NOT_UNDER_ASAN)
    set(in_asan_run FALSE)
  endif()
  foreach(label resources accuracy browser soak)
    if(label IN_LIST ARG_LABELS)
      set(in_asan_run FALSE)
    endif()
  endforeach()
  if(in_asan_run)
    add_dependencies(taaco_asan_tests ${name})
  endif()
  add_dependencies(taaco_tests ${name})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  if(NOT ARG_OWN_HEADERS)
    # -pthread, which gRPC's and Abseil's targets give the headers' target,
    # on every test, so that all have the flags the headers were compiled
    # with.
    target_compile_options(${name} PRIVATE -pthread)
    target_precompile_headers(${name} REUSE_FROM taaco_test_headers)
  endif()
  # A test that skips (e.g. for a CPU feature this machine lacks) is
  # reported as skipped, not as passed.
  # An empty property value would shift the ones after it.
  set(fixtures)
  if(ARG_FIXTURES)
    set(fixtures FIXTURES_REQUIRED "${ARG_FIXTURES}")
  endif()
  set(cost)
  if(ARG_LONG)
    set(cost COST 100)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin"
      SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
      LABELS "${ARG_LABELS}"
      ${fixtures}
      ${cost}
    DISCOVERY_TIMEOUT 60)
endfunction()

taaco_test(gradient_check_test SOURCES core/nn/gradient_check_test.cc LIBS taaco_core
  LABELS kernels)
taaco_test(adam_optimizer_test SOURCES core/nn/adam_optimizer_test.cc
  LIBS taaco_core)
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
taaco_test(wordnet_senses_test SOURCES core/text/wordnet_senses_test.cc
  LIBS taaco_core LABELS threads)
add_library(taaco_test_support STATIC core/synthetic_user.cc)
target_include_directories(taaco_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_test_support PUBLIC taaco_core)
add_library(taaco_in_process_services STATIC stack/in_process_services.cc)
target_include_directories(taaco_in_process_services PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_in_process_services PUBLIC
  concept_scoring_service feedback_ingest_service personalization_service
  taaco_server taaco_testing)
add_library(taaco_stack_test_support STATIC stack/stack_test_support.cc)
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
taaco_test(model_store_test
  SOURCES services/personalization/model_store_test.cc
  LIBS personalization_service taaco_testing)
add_library(taaco_fake_training_sources STATIC
  services/personalization/fake_training_sources.cc)
target_link_libraries(taaco_fake_training_sources PUBLIC
  personalization_service taaco_test_support)
taaco_test(population_prior_test
  SOURCES services/personalization/population_prior_test.cc
  LIBS taaco_fake_training_sources taaco_testing)
taaco_test(user_model_training_test
  SOURCES services/personalization/user_model_training_test.cc
  LIBS taaco_fake_training_sources taaco_testing)
taaco_test(personalization_service_test
  SOURCES services/personalization/personalization_service_test.cc
  LIBS personalization_service taaco_testing GTest::gmock LABELS threads)
taaco_test(decision_group_codec_test
  SOURCES services/personalization/decision_group_codec_test.cc
  LIBS personalization_service)
taaco_test(training_fingerprint_test
  SOURCES services/personalization/training_fingerprint_test.cc
  LIBS personalization_service)
taaco_test(training_outcome_test
  SOURCES services/personalization/training_outcome_test.cc
  LIBS personalization_service)
taaco_test(remote_embedder_test
  SOURCES services/personalization/remote_embedder_test.cc
  LIBS personalization_service GTest::gmock)
taaco_test(remote_training_sources_test
  SOURCES services/personalization/remote_training_sources_test.cc
  LIBS personalization_service GTest::gmock)
taaco_test(training_queue_test SOURCES services/personalization/training_queue_test.cc
  LIBS personalization_service LABELS threads)
taaco_test(model_registry_test SOURCES services/personalization/model_registry_test.cc
  LIBS personalization_service taaco_test_support taaco_testing LABELS threads)
taaco_test(feedback_ingest_service_test
  SOURCES services/feedback_ingest/feedback_ingest_service_test.cc
  LIBS feedback_ingest_service taaco_testing GTest::gmock LABELS threads)
taaco_test(personalization_trainer_test
  SOURCES services/feedback_ingest/personalization_trainer_test.cc
  LIBS feedback_ingest_service GTest::gmock LABELS threads)
taaco_test(feedback_batch_plan_test
  SOURCES services/feedback_ingest/feedback_batch_plan_test.cc
  LIBS feedback_ingest_service)
taaco_test(feedback_validation_test
  SOURCES services/feedback_ingest/feedback_validation_test.cc
  LIBS feedback_ingest_service)

taaco_test(service_binaries_test SOURCES stack/service_binaries_test.cc
  LIBS taaco_stack_test_support taaco_testing taaco_proto taaco_kernels grpc_standard_proto reflection_client
  LABELS threads NEEDS_STACK NEEDS taaco-grpc-call)
taaco_test(proto_round_trip_test SOURCES proto/proto_round_trip_test.cc
  LIBS taaco_proto)

taaco_test(score_calibration_test SOURCES tools/score_calibration_test.cc
  LIBS taaco_eval)
taaco_test(evaluation_split_test SOURCES tools/evaluation_split_test.cc
  LIBS taaco_eval)
# Accuracy on the dataset: full-size trainings, left out of sanitizer runs.
taaco_test(eval_quick_test SOURCES tools/eval_quick_test.cc
  LIBS nlohmann_json::nlohmann_json LABELS accuracy NEEDS taaco-eval)

taaco_test(concept_scoring_service_test SOURCES services/concept_scoring/concept_scoring_service_test.cc
  LIBS concept_scoring_service taaco_server taaco_testing GTest::gmock
  LABELS threads)

taaco_test(llm_scorer_test
  SOURCES services/concept_scoring/llm_scorer_test.cc
  LIBS concept_scoring_service taaco_testing LABELS threads)
taaco_test(rating_parser_test
  SOURCES services/concept_scoring/rating_parser_test.cc
  LIBS concept_scoring_service)
taaco_test(concept_text_embedder_test
  SOURCES services/concept_scoring/concept_text_embedder_test.cc
  LIBS concept_scoring_service taaco_testing LABELS threads)
taaco_test(pair_scorer_test SOURCES services/concept_scoring/pair_scorer_test.cc
  LIBS concept_scoring_service taaco_testing LABELS threads)

taaco_test(score_cache_test SOURCES services/concept_scoring/score_cache_test.cc
  LIBS concept_scoring_service taaco_testing LABELS threads)

taaco_test(concept_ids_test SOURCES services/personalization/concept_ids_test.cc
  LIBS personalization_service LABELS threads)

taaco_test(score_fetcher_test SOURCES services/personalization/score_fetcher_test.cc
  LIBS personalization_service taaco_testing taaco_test_support LABELS threads)

taaco_test(feedback_store_test SOURCES services/feedback_ingest/feedback_store_test.cc
  LIBS feedback_ingest_service taaco_storage taaco_testing LABELS threads)

taaco_test(access_matrix_test SOURCES stack/access_matrix_test.cc
  LIBS taaco_stack_test_support taaco_auth grpc_standard_proto
  reflection_client LABELS threads NEEDS_STACK)
target_compile_definitions(access_matrix_test PRIVATE
  TAACO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

taaco_test(persona_accuracy_test SOURCES stack/persona_accuracy_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)

taaco_test(decision_correction_test
  SOURCES stack/decision_correction_test.cc
  LIBS taaco_stack_test_support LABELS threads NEEDS_STACK)
taaco_test(user_deletion_test SOURCES stack/user_deletion_test.cc
  LIBS taaco_stack_test_support LABELS threads NEEDS_STACK)

taaco_test(population_prior_end_to_end_test
  SOURCES stack/population_prior_end_to_end_test.cc
  LIBS taaco_stack_test_support personalization_service
  LABELS threads NEEDS_STACK LONG)

taaco_test(feedback_replicas_test SOURCES stack/feedback_replicas_test.cc
  LIBS taaco_stack_test_support)

taaco_test(persona_correction_test SOURCES stack/persona_correction_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)
taaco_test(model_promotion_test SOURCES stack/model_promotion_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core
  LABELS accuracy NEEDS_STACK)
taaco_test(model_rollback_test SOURCES stack/model_rollback_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)
taaco_test(decision_replicas_test SOURCES stack/decision_replicas_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)
taaco_test(replicas_end_to_end_test SOURCES stack/replicas_end_to_end_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK LONG NOT_UNDER_ASAN)

taaco_test(metrics_test SOURCES stack/metrics_test.cc
  LIBS taaco_stack_test_support CURL::libcurl nlohmann_json::nlohmann_json
  LABELS threads NEEDS_STACK)

taaco_test(end_to_end_test SOURCES stack/end_to_end_test.cc
  LIBS taaco_stack_test_support taaco_api taaco_core GTest::gmock
  LABELS threads NEEDS_STACK NEEDS taaco-grpc-call)

# docker-compose.yml and the Dockerfile, validated without a Docker engine.
# Label config: the deploy files and the docs checked against the binaries
# (static checks, which the release run covers and a sanitizer adds
# nothing to).
add_test(NAME deploy_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_deploy.py)
set_tests_properties(deploy_config_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin" LABELS config)

add_test(NAME monitoring_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_monitoring.py)
set_tests_properties(monitoring_config_check PROPERTIES LABELS config)

add_test(NAME k8s_config_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_k8s.py)
set_tests_properties(k8s_config_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin" LABELS config)

# The flag tables of docs/reference.md are the binaries' own flags.
add_test(NAME flag_tables_check
  COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/flag-tables --check
    ${PROJECT_SOURCE_DIR}/docs/reference.md)
set_tests_properties(flag_tables_check PROPERTIES
  ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin" LABELS config)

taaco_test(llm_fewshot_test SOURCES tools/llm_fewshot_test.cc
  LIBS taaco_eval taaco_testing LABELS threads)

taaco_test(request_validation_test SOURCES api/request_validation_test.cc
  LIBS taaco_api)
taaco_test(request_limits_test SOURCES api/request_limits_test.cc
  LIBS taaco_proto)

taaco_test(llm_hardening_test SOURCES services/concept_scoring/llm_hardening_test.cc
  LIBS concept_scoring_service taaco_server taaco_testing LABELS threads)
taaco_test(printable_excerpt_test SOURCES util/printable_excerpt_test.cc
  LIBS taaco_util)

taaco_test(hostile_input_test SOURCES stack/hostile_input_test.cc
  LIBS taaco_stack_test_support taaco_api personalization_service
  grpc_standard_proto SQLite::SQLite3 LABELS threads NEEDS_STACK LONG)

# Time and memory bounds, meaningless under a sanitizer: .ci/run's
# sanitizer stages leave the label out.
taaco_test(resource_bounds_test SOURCES stack/resource_bounds_test.cc
  LIBS taaco_stack_test_support LABELS resources NEEDS_STACK LONG)

taaco_test(retrain_scheduler_test SOURCES services/feedback_ingest/retrain_scheduler_test.cc
  LIBS feedback_ingest_service LABELS threads)

taaco_test(concurrency_stress_test SOURCES stack/concurrency_stress_test.cc
  LIBS taaco_in_process_services LABELS threads)

taaco_test(token_verifier_test SOURCES auth/token_verifier_test.cc LIBS taaco_auth)
taaco_test(access_policy_test SOURCES auth/access_policy_test.cc
  LIBS taaco_auth taaco_proto)
taaco_test(watched_file_test SOURCES util/watched_file_test.cc LIBS taaco_util)

# Trains the population prior on two whole personas: label accuracy, like
# the other full-size trainings (the sanitizer runs leave them out).
taaco_test(unseen_wording_test SOURCES stack/unseen_wording_test.cc
  LIBS taaco_stack_test_support taaco_util LABELS accuracy NEEDS_STACK LONG)

taaco_test(connection_limit_test SOURCES server/connection_limit_test.cc
  LIBS taaco_server grpc_standard_proto LABELS threads)
taaco_test(size_limited_sync_method_test
  SOURCES server/size_limited_sync_method_test.cc LIBS taaco_server
  LABELS threads)
taaco_test(metrics_endpoint_test SOURCES metrics/metrics_endpoint_test.cc
  LIBS taaco_metrics LABELS threads)

taaco_test(storage_health_test SOURCES stack/storage_health_test.cc
  LIBS taaco_stack_test_support taaco_testing grpc_standard_proto NEEDS_STACK)

taaco_test(user_pseudonym_test SOURCES util/user_pseudonym_test.cc
  LIBS taaco_util)
taaco_test(structured_log_test SOURCES util/structured_log_test.cc
  LIBS taaco_util nlohmann_json::nlohmann_json)

taaco_test(idle_connections_test SOURCES stack/idle_connections_test.cc
  LIBS taaco_stack_test_support OpenSSL::SSL LABELS resources NEEDS_STACK)

taaco_test(malformed_request_test SOURCES stack/malformed_request_test.cc
  LIBS taaco_stack_test_support NEEDS_STACK)

# Minutes of steady traffic: `scripts/test --soak` runs it, the plain test
# run leaves it out.
taaco_test(soak_test SOURCES stack/soak_test.cc
  LIBS taaco_stack_test_support LABELS soak NEEDS_STACK)

taaco_test(suggest_questions_test
  SOURCES services/personalization/suggest_questions_test.cc
  LIBS taaco_in_process_services LABELS threads)
# The caregiver app's own code: cpp-httplib's threads are Debian's
# uninstrumented library, so these stay out of the ThreadSanitizer stage
# (which would build the app for them) and run under ASan and release.
taaco_test(web_server_test SOURCES services/caregiver_web/web_server_test.cc
  LIBS caregiver_web taaco_stack_test_support nlohmann_json::nlohmann_json
  OWN_HEADERS)
taaco_test(caregiver_api_test
  SOURCES services/caregiver_web/caregiver_api_test.cc
  LIBS caregiver_web taaco_in_process_services nlohmann_json::nlohmann_json
  OWN_HEADERS)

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
  LABELS browser FIXTURES browser_deps NEEDS_STACK OWN_HEADERS
  NEEDS taaco-caregiver-web taaco-admin)
target_compile_definitions(caregiver_app_test PRIVATE
  TAACO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TAACO_BINARY_DIR="${PROJECT_BINARY_DIR}")
