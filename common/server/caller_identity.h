#ifndef TAACO_COMMON_SERVER_CALLER_IDENTITY_H_
#define TAACO_COMMON_SERVER_CALLER_IDENTITY_H_

#include <string>

#include "grpcpp/server_context.h"

namespace taaco {

// Who is calling, for quotas: the host the call came from ("ipv4:10.0.0.7",
// the port dropped, since a client can open connections from any port).
std::string CallerOf(const grpc::ServerContextBase& context);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_CALLER_IDENTITY_H_
