#include "common/metrics/rpc_metrics_interceptor.h"

#include <chrono>

#include "absl/status/status.h"
#include "common/metrics/metrics_registry.h"
#include "google/protobuf/descriptor.h"

namespace taaco::metrics {
namespace {

class RpcMetricsInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit RpcMetricsInterceptor(
      const RpcMetricsInterceptorFactory::MethodMetrics& metrics)
      : metrics_(metrics), start_(std::chrono::steady_clock::now()) {}

  void Intercept(
      grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const int code = static_cast<int>(methods->GetSendStatus().error_code());
      metrics_.by_code[code >= 0 && code < 17 ? code : 2]->Increment();
      metrics_.latency->Observe(std::chrono::duration<double>(
                                    std::chrono::steady_clock::now() - start_)
                                    .count());
    }
    methods->Proceed();
  }

 private:
  const RpcMetricsInterceptorFactory::MethodMetrics& metrics_;
  const std::chrono::steady_clock::time_point start_;
};

}  // namespace

RpcMetricsInterceptorFactory::MethodMetrics
RpcMetricsInterceptorFactory::MakeMethod(const std::string& server,
                                         const std::string& method) {
  MethodMetrics metrics;
  metrics.latency = &Histogram(
      "taaco_rpc_latency_seconds",
      "Server-side time from a call's arrival to its status, by method",
      LatencyBuckets(), {{"server", server}, {"method", method}});
  for (int code = 0; code < 17; ++code) {
    metrics.by_code[code] = &Counter(
        "taaco_rpc_requests_total", "Calls answered, by method and status code",
        {{"server", server},
         {"method", method},
         {"code",
          absl::StatusCodeToString(static_cast<absl::StatusCode>(code))}});
  }
  return metrics;
}

RpcMetricsInterceptorFactory::RpcMetricsInterceptorFactory(
    const std::string& server, const std::vector<std::string>& service_names) {
  const google::protobuf::DescriptorPool* pool =
      google::protobuf::DescriptorPool::generated_pool();
  auto add = [&](const std::string& full_name) {
    methods_.emplace(
        full_name,
        MakeMethod(server, full_name.substr(full_name.rfind('/') + 1)));
  };
  for (const std::string& name : service_names) {
    const google::protobuf::ServiceDescriptor* service =
        pool->FindServiceByName(name);
    if (service == nullptr) continue;
    for (int i = 0; i < service->method_count(); ++i) {
      add("/" + name + "/" + service->method(i)->name());
    }
  }
  add("/grpc.health.v1.Health/Check");
  add("/grpc.health.v1.Health/Watch");
  add("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo");
  other_ = MakeMethod(server, "other");
}

grpc::experimental::Interceptor*
RpcMetricsInterceptorFactory::CreateServerInterceptor(
    grpc::experimental::ServerRpcInfo* info) {
  auto it = methods_.find(info->method());
  return new RpcMetricsInterceptor(it == methods_.end() ? other_ : it->second);
}

}  // namespace taaco::metrics
