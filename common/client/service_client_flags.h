#ifndef TAACO_COMMON_CLIENT_SERVICE_CLIENT_FLAGS_H_
#define TAACO_COMMON_CLIENT_SERVICE_CLIENT_FLAGS_H_

#include "common/client/channel_security.h"

namespace taaco {

// A service's calls to other services: --tls_ca, --tls_client_cert,
// --tls_client_key and --auth_token_file (its own service token).
ChannelSecurityOptions ServiceClientSecurityFromFlags();

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_SERVICE_CLIENT_FLAGS_H_
