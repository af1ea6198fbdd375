#ifndef TAACO_COMMON_CLIENT_CALL_DEADLINE_H_
#define TAACO_COMMON_CLIENT_CALL_DEADLINE_H_

#include <chrono>

#include "absl/time/time.h"

namespace taaco {

// The deadline of a call given `timeout` from now, in the form
// grpc::ClientContext::set_deadline takes.
inline std::chrono::system_clock::time_point DeadlineIn(
    absl::Duration timeout) {
  return std::chrono::system_clock::now() +
         absl::ToChronoMilliseconds(timeout);
}

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_CALL_DEADLINE_H_
