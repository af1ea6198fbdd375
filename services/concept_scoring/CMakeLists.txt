add_library(concept_scoring_service STATIC
  concept_scoring_service.cc
  llm_scorer.cc
  pair_scorer.cc
  rating_parser.cc
  score_cache.cc
  concept_text_embedder.cc)
target_include_directories(concept_scoring_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(concept_scoring_service PUBLIC
  taaco_api taaco_proto taaco_core taaco_util taaco_storage taaco_llm taaco_server)

add_executable(taaco-concept-scoring main.cc)
target_link_libraries(taaco-concept-scoring PRIVATE
  concept_scoring_service taaco_server absl::flags absl::flags_parse)
