// taaco-grpc-call: a grpcurl-style client for any gRPC server with
// reflection, for operators and load tests on machines without grpcurl.
//   taaco-grpc-call ADDRESS list
//   taaco-grpc-call ADDRESS describe taaco.v1.Personalization
//   taaco-grpc-call ADDRESS taaco.v1.Personalization/Predict '{"userId": ...}'
// A request of "-" is read from standard input. Over TLS with a token:
//   taaco-grpc-call --tls_ca=ca.pem --token_file=robot.token ADDRESS ...
#include <cstdio>
#include <iostream>
#include <iterator>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/client/channel_security.h"
#include "common/client/tool_client_flags.h"
#include "tools/grpc_call/reflection_client.h"

ABSL_FLAG(double, timeout, 30, "Deadline of the call, seconds");

int main(int argc, char** argv) {
  std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  if (args.size() < 3) {
    std::fprintf(
        stderr,
        "usage: %s ADDRESS list | describe SERVICE | SERVICE/METHOD JSON\n",
        args[0]);
    return 2;
  }
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      taaco::MakeServiceChannel(args[1], taaco::ToolClientSecurityFromFlags());
  if (!channel.ok()) {
    std::fprintf(stderr, "%s\n", channel.status().ToString().c_str());
    return 2;
  }
  taaco::ReflectionClient client(*std::move(channel));
  const std::string verb = args[2];
  if (verb == "list") {
    absl::StatusOr<std::vector<std::string>> services = client.ListServices();
    if (!services.ok()) {
      std::fprintf(stderr, "%s\n", services.status().ToString().c_str());
      return 1;
    }
    for (const std::string& service : *services)
      std::printf("%s\n", service.c_str());
    return 0;
  }
  if (verb == "describe" && args.size() >= 4) {
    absl::StatusOr<std::vector<std::string>> methods =
        client.DescribeService(args[3]);
    if (!methods.ok()) {
      std::fprintf(stderr, "%s\n", methods.status().ToString().c_str());
      return 1;
    }
    for (const std::string& method : *methods)
      std::printf("%s\n", method.c_str());
    return 0;
  }
  std::string request = args.size() >= 4 ? args[3] : "{}";
  if (request == "-") {
    request.assign(std::istreambuf_iterator<char>(std::cin),
                   std::istreambuf_iterator<char>());
  }
  absl::StatusOr<std::string> response =
      client.Call(verb, request, absl::GetFlag(FLAGS_timeout));
  if (!response.ok()) {
    std::fprintf(stderr, "ERROR: %s\n", response.status().ToString().c_str());
    return 1;
  }
  std::printf("%s\n", response->c_str());
  return 0;
}
