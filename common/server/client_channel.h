#ifndef TAACO_COMMON_SERVER_CLIENT_CHANNEL_H_
#define TAACO_COMMON_SERVER_CLIENT_CHANNEL_H_

#include <memory>
#include <string>

#include "grpcpp/channel.h"

namespace taaco {

// A channel from one TAACo service to another, accepting and sending
// messages up to limits::kMessageBytes like the servers do, so that
// whatever one service accepted another can always read back (a user's
// feedback can never become unreadable to the trainer).
std::shared_ptr<grpc::Channel> MakeServiceChannel(const std::string& address);

}  // namespace taaco

#endif  // TAACO_COMMON_SERVER_CLIENT_CHANNEL_H_
