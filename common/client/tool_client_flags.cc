#include "common/client/tool_client_flags.h"

#include "absl/flags/flag.h"
#include "common/client/client_tls_flags.h"

ABSL_FLAG(std::string, token, "",
          "Bearer token sent with every call (taaco-admin token prints one)");
ABSL_FLAG(std::string, token_file, "",
          "File holding the bearer token (instead of --token, which other "
          "users of this machine can see in the process list)");

namespace taaco {

ChannelSecurityOptions ToolClientSecurityFromFlags() {
  ChannelSecurityOptions options = ClientTlsFromFlags();
  options.token = absl::GetFlag(FLAGS_token);
  options.token_file = absl::GetFlag(FLAGS_token_file);
  return options;
}

}  // namespace taaco
