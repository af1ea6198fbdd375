#ifndef TAACO_COMMON_SERVER_TERMINATION_SIGNAL_H_
#define TAACO_COMMON_SERVER_TERMINATION_SIGNAL_H_

namespace taaco {

// Blocks SIGINT and SIGTERM in the calling thread and, because signal masks
// are inherited, in every thread it creates later. Call first thing in main,
// before gRPC starts its threads, so that only WaitForTerminationSignal sees
// them.
void BlockTerminationSignals();

// Waits until SIGINT or SIGTERM arrives; returns the signal number.
int WaitForTerminationSignal();

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_TERMINATION_SIGNAL_H_
