// taaco-feedback-ingest: durable feedback store that triggers retraining.
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/server/service_host.h"
#include "common/server/termination_signal.h"
#include "common/util/structured_log.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50053",
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, db, "var/feedback_ingest.db", "SQLite file of this service");
ABSL_FLAG(std::string, port_file, "",
          "If set, the bound port is written here once serving");
ABSL_FLAG(std::string, personalization_addr, "127.0.0.1:50052", "personalization service address");
ABSL_FLAG(std::string, scoring_addr, "127.0.0.1:50051", "concept-scoring service address");

namespace {

// Not built yet: every method answers UNIMPLEMENTED (the generated default).
class FeedbackIngestService final : public taaco::v1::FeedbackIngest::Service {};

}  // namespace

int main(int argc, char** argv) {
  taaco::BlockTerminationSignals();
  absl::ParseCommandLine(argc, argv);
  FeedbackIngestService service;
  taaco::ServiceHost host("feedback-ingest");
  host.AddService(&service, "taaco.v1.FeedbackIngest");
  if (absl::Status status =
          host.Start(absl::GetFlag(FLAGS_listen), absl::GetFlag(FLAGS_port_file));
      !status.ok()) {
    taaco::Log(taaco::LogLevel::kError, "start_failed",
               {{"error", std::string(status.message())}});
    return 1;
  }
  host.RunUntilTerminated();
  return 0;
}
