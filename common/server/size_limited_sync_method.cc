#include "common/server/size_limited_sync_method.h"

#include <cstdio>
#include <cstdlib>

#include "google/protobuf/descriptor.h"

namespace taaco {

int MethodIndex(const char* service_full_name, const char* method) {
  const google::protobuf::ServiceDescriptor* service =
      google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(
          service_full_name);
  const google::protobuf::MethodDescriptor* found =
      service == nullptr ? nullptr : service->FindMethodByName(method);
  if (found == nullptr) {
    std::fprintf(stderr, "no method %s in service %s\n", method,
                 service_full_name);
    std::abort();
  }
  return found->index();
}

}  // namespace taaco
