# Prometheus metrics: the process's registry, metrics read at scrape time,
# per-RPC counters and latencies, and the /metrics endpoint.
add_library(taaco_metrics STATIC
  metrics_endpoint.cc
  metrics_registry.cc
  rpc_metrics_interceptor.cc
  scrape_time_metrics.cc)
target_include_directories(taaco_metrics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_metrics PUBLIC
  prometheus-cpp::core prometheus-cpp::pull gRPC::grpc++
  absl::flags absl::status absl::statusor absl::strings absl::synchronization
  absl::flat_hash_map)
