add_library(feedback_ingest_service STATIC
  feedback_batch_plan.cc
  feedback_ingest_service.cc
  feedback_store.cc
  feedback_store_writer.cc
  feedback_validation.cc
  personalization_trainer.cc
  retrain_scheduler.cc)
target_include_directories(feedback_ingest_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(feedback_ingest_service PUBLIC
  taaco_api taaco_proto taaco_core taaco_util taaco_storage taaco_server)

add_executable(taaco-feedback-ingest main.cc)
target_link_libraries(taaco-feedback-ingest PRIVATE
  feedback_ingest_service taaco_server absl::flags absl::flags_parse)
