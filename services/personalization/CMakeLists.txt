add_library(personalization_service STATIC
  concept_ids.cc
  decision_group_codec.cc
  decision_journal.cc
  model_registry.cc
  model_store.cc
  personalization_service.cc
  personalization_service_decisions.cc
  personalization_service_models.cc
  population_prior.cc
  training_fingerprint.cc
  remote_embedder.cc
  remote_training_sources.cc
  score_fetcher.cc
  training_outcome.cc
  training_queue.cc
  user_model_training.cc)
target_include_directories(personalization_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(personalization_service PUBLIC
  taaco_api taaco_proto taaco_core taaco_util taaco_storage taaco_audit taaco_server
  PkgConfig::ZSTD)

add_executable(taaco-personalization main.cc)
target_link_libraries(taaco-personalization PRIVATE
  personalization_service taaco_server absl::flags absl::flags_parse)
