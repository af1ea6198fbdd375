#ifndef TAACO_COMMON_SERVER_GRPC_EXECUTOR_H_
#define TAACO_COMMON_SERVER_GRPC_EXECUTOR_H_

namespace taaco {

// With --grpc_inline_executor (the default), switches off the thread pool
// of gRPC's default executor, so that the transport work gRPC hands to it
// runs on the thread that queued it. On two cores each such hand-off was a
// wake-up and a context switch, often preempting the thread that queued
// it: at concurrency 8 the executor thread made a quarter of the
// personalization server's socket writes.
// Call first thing in main, before any gRPC object exists: gRPC allows the
// switch only while nothing is queued. gRPC stays initialized for the
// process's lifetime. The switch is gRPC's internal
// grpc_core::Executor::SetThreadingDefault, exported by the libgrpc this
// project builds against (Debian's 1.51); without that symbol the build
// fails to link rather than misbehaving.
void ConfigureGrpcExecutor();

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_GRPC_EXECUTOR_H_
