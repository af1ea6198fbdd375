// taaco-concept-scoring: concept scores and language embeddings over gRPC.
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/server/service_host.h"
#include "common/server/termination_signal.h"
#include "common/util/structured_log.h"
#include "services/concept_scoring/concept_scoring_service.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50051",
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, db, "var/concept_scoring.db",
          "SQLite file of the score and embedding cache");
ABSL_FLAG(std::string, port_file, "",
          "If set, the bound port is written here once serving");

int main(int argc, char** argv) {
  taaco::BlockTerminationSignals();
  absl::ParseCommandLine(argc, argv);
  taaco::ConceptScoringService service;
  taaco::ServiceHost host("concept-scoring");
  host.AddService(&service, "taaco.v1.ConceptScoring");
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
