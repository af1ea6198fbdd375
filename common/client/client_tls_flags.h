#ifndef TAACO_COMMON_CLIENT_CLIENT_TLS_FLAGS_H_
#define TAACO_COMMON_CLIENT_CLIENT_TLS_FLAGS_H_

#include "common/client/channel_security.h"

namespace taaco {

// --tls_ca, --tls_client_cert and --tls_client_key; no token.
ChannelSecurityOptions ClientTlsFromFlags();

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_CLIENT_TLS_FLAGS_H_
