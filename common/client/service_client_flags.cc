#include "common/client/service_client_flags.h"

#include "absl/flags/flag.h"
#include "common/client/client_tls_flags.h"

ABSL_FLAG(std::string, auth_token_file, "",
          "File holding this service's own token for its calls to other "
          "services (read again when it changes)");

namespace taaco {

ChannelSecurityOptions ServiceClientSecurityFromFlags() {
  ChannelSecurityOptions options = ClientTlsFromFlags();
  options.token_file = absl::GetFlag(FLAGS_auth_token_file);
  return options;
}

}  // namespace taaco
