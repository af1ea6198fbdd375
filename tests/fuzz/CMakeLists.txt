# libFuzzer targets (TAACO_FUZZ=ON, clang; scripts/fuzz builds and runs
# them). Each has a seed corpus in corpus/<target>/.
function(taaco_fuzzer name source define)
  add_executable(${name} ${source} ${ARGN})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE ${define})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

set(parser_libs taaco_api taaco_core taaco_llm concept_scoring_service
    feedback_ingest_service)
foreach(target preferences_jsonl vocabulary_json rating openai_reply
        model_blob feedback_validation)
  string(TOUPPER ${target} upper)
  taaco_fuzzer(${target}_fuzzer parsers_fuzzer.cc TAACO_FUZZ_${upper})
  target_link_libraries(${target}_fuzzer PRIVATE ${parser_libs})
endforeach()

foreach(service concept_scoring feedback_ingest personalization)
  string(TOUPPER ${service} upper)
  taaco_fuzzer(${service}_rpc_fuzzer rpc_fuzzer.cc TAACO_FUZZ_${upper})
  target_link_libraries(${service}_rpc_fuzzer PRIVATE taaco_in_process_services)
endforeach()

# How the committed seed corpora were written (not run by scripts/fuzz).
add_executable(fuzz_seed_writer seed_writer.cc)
target_include_directories(fuzz_seed_writer PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(fuzz_seed_writer PRIVATE taaco_core taaco_proto)
