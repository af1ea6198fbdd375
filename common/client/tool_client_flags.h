#ifndef TAACO_COMMON_CLIENT_TOOL_CLIENT_FLAGS_H_
#define TAACO_COMMON_CLIENT_TOOL_CLIENT_FLAGS_H_

#include "common/client/channel_security.h"

namespace taaco {

// A tool's calls: --tls_ca, --tls_client_cert, --tls_client_key and
// --token or --token_file.
ChannelSecurityOptions ToolClientSecurityFromFlags();

}  // namespace taaco

#endif  // TAACO_COMMON_CLIENT_TOOL_CLIENT_FLAGS_H_
