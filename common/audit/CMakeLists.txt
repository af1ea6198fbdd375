# Each service's append-only audit log (who changed or read whose data).
add_library(taaco_audit STATIC audit_log.cc)
target_include_directories(taaco_audit PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_audit PUBLIC
  taaco_storage taaco_metrics taaco_util absl::status absl::statusor
  absl::strings absl::synchronization absl::time)
