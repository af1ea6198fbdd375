#ifndef TAACO_COMMON_SERVER_LOGGED_USER_IDS_FLAGS_H_
#define TAACO_COMMON_SERVER_LOGGED_USER_IDS_FLAGS_H_

#include "absl/status/status.h"

namespace taaco {

// Applies --log_user_ids (pseudonym, the default, or plain) and
// --log_pseudonym_key_file to LoggedUserId; a service calls it at start-up,
// so that a key file it cannot read stops it there (INVALID_ARGUMENT naming
// the flag).
absl::Status ConfigureLoggedUserIdsFromFlags();

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_LOGGED_USER_IDS_FLAGS_H_
