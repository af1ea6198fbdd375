#include "common/server/grpc_executor.h"

#include "absl/flags/flag.h"
#include "grpc/grpc.h"

ABSL_FLAG(bool, grpc_inline_executor, true,
          "Run gRPC's default-executor work on the thread that queues it "
          "instead of on gRPC's executor threads");

// gRPC's internal executor (src/core/lib/iomgr/executor.h, not installed);
// only the one static member used here is declared.
namespace grpc_core {
class Executor {
 public:
  static void SetThreadingDefault(bool threading);
};
}  // namespace grpc_core

namespace taaco {

void ConfigureGrpcExecutor() {
  if (!absl::GetFlag(FLAGS_grpc_inline_executor)) return;
  grpc_init();  // never shut down: the setting must outlive every gRPC user
  grpc_core::Executor::SetThreadingDefault(false);
}

}  // namespace taaco
