#ifndef TAACO_COMMON_METRICS_RPC_METRICS_INTERCEPTOR_H_
#define TAACO_COMMON_METRICS_RPC_METRICS_INTERCEPTOR_H_

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "grpcpp/support/server_interceptor.h"
#include "prometheus/counter.h"
#include "prometheus/histogram.h"

namespace taaco::metrics {

// Counts every RPC a server answers by method and status code
// (`taaco_rpc_requests_total`) and records its latency from arrival to
// status (`taaco_rpc_latency_seconds`). Only the server's own methods get a
// label of their own; any other name a caller sends is counted as "other",
// so callers cannot grow the label set.
class RpcMetricsInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  // `service_names`: the full names of the services served (e.g.
  // "taaco.v1.Personalization"); their methods come from the generated
  // descriptors. Health and reflection are added.
  RpcMetricsInterceptorFactory(const std::string& server,
                               const std::vector<std::string>& service_names);

  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override;

  // The metrics of one method, made once.
  struct MethodMetrics {
    prometheus::Histogram* latency;
    std::array<prometheus::Counter*, 17> by_code;  // grpc::StatusCode 0-16
  };

 private:
  MethodMetrics MakeMethod(const std::string& server,
                           const std::string& method);

  absl::flat_hash_map<std::string, MethodMetrics> methods_;
  MethodMetrics other_;
};

}  // namespace taaco::metrics

#endif  // TAACO_COMMON_METRICS_RPC_METRICS_INTERCEPTOR_H_
