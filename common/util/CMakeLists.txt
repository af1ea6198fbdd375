# Small helpers with no gRPC dependency.
add_library(taaco_util STATIC
  structured_log.cc
  text_normalization.cc
  data_dir.cc
  allocator_tuning.cc
  periodic_task.cc
  worker_pool.cc
  file_contents.cc
  free_memory_trimmer.cc
  loopback_address.cc
  fnv_hash.cc
  monotonic_clock.cc
  port_file.cc
  printable_excerpt.cc
  random_id.cc
  token_bucket.cc
  user_pseudonym.cc
  watched_file.cc)
target_include_directories(taaco_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_util PUBLIC
  absl::status absl::statusor absl::strings absl::time absl::synchronization
  absl::flat_hash_map absl::random_random OpenSSL::Crypto)
