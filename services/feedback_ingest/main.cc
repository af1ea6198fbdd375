// taaco-feedback-ingest: durable feedback store that triggers retraining.
#include <algorithm>
#include <string>

#include "absl/flags/flag.h"
#include "common/api/grpc_status.h"
#include "common/client/service_client_flags.h"
#include "common/core/domain/dataset_loader.h"
#include "common/server/audit_log_flags.h"
#include "common/server/service_host.h"
#include "common/server/service_main.h"
#include "common/util/data_dir.h"
#include "common/util/structured_log.h"
#include "grpcpp/grpcpp.h"
#include "services/feedback_ingest/feedback_ingest_service.h"
#include "services/feedback_ingest/personalization_trainer.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50053",
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, db, "var/feedback_ingest.db",
          "SQLite file of this service, or a postgresql:// URL that any "
          "number of replicas share (its password from PGPASSFILE or "
          "PGPASSWORD, never in the URL)");
ABSL_FLAG(std::string, personalization_addr, "127.0.0.1:50052",
          "personalization service address (retrain requests)");
ABSL_FLAG(std::string, data_dir, "",
          "TAACo dataset; its concepts.json is new users' factory vocabulary "
          "(default: $TAACO_DATA_DIR or ../shared/taaco-data)");
ABSL_FLAG(int, retrain_quiet_ms, 300,
          "Send a user's retrain once their feedback paused this long");
ABSL_FLAG(int, retrain_max_delay_ms, 3000,
          "Send a user's retrain at the latest this long after their first "
          "unsent change, even while feedback keeps coming");
ABSL_FLAG(int, retrain_concurrency, 4,
          "Retrains in flight at once (each waits until its model is built)");
ABSL_FLAG(int, retrain_deadline_s, 900,
          "How long one retrain may take, queueing in personalization "
          "included, before it is sent again");

int main(int argc, char** argv) {
  absl::StatusOr<taaco::ServerSecurityOptions> security =
      taaco::ParseServiceFlags(argc, argv);
  if (!security.ok())
    return taaco::FailedStart("start_failed", security.status());

  const std::string data_dir =
      taaco::ResolveDataDir(absl::GetFlag(FLAGS_data_dir));
  absl::StatusOr<taaco::Vocabulary> factory =
      taaco::TaacoDataset(data_dir).LoadFactoryVocabulary();
  if (!factory.ok()) {
    taaco::Log(taaco::LogLevel::kWarning, "no_factory_vocabulary",
               {{"data_dir", data_dir},
                {"error", std::string(factory.status().message())}});
    factory = taaco::Vocabulary();
  }
  const std::string db = absl::GetFlag(FLAGS_db);
  auto store_open_failed = [&db](const absl::Status& status) {
    return taaco::FailedStoreOpen("store_open_failed", db, status);
  };
  absl::StatusOr<std::unique_ptr<taaco::FeedbackStore>> store =
      taaco::FeedbackStore::Open(db, *factory);
  if (!store.ok()) return store_open_failed(store.status());
  absl::StatusOr<std::unique_ptr<taaco::AuditLog>> audit_log =
      taaco::OpenAuditLogFromFlags(db, taaco::FeedbackStore::Schema(),
                                   "feedback-ingest");
  if (!audit_log.ok()) return store_open_failed(audit_log.status());
  absl::StatusOr<std::shared_ptr<grpc::Channel>> personalization_channel =
      taaco::MakeServiceChannel(absl::GetFlag(FLAGS_personalization_addr),
                                taaco::ServiceClientSecurityFromFlags());
  if (!personalization_channel.ok()) {
    return taaco::FailedStart("start_failed", personalization_channel.status());
  }
  std::unique_ptr<taaco::v1::Personalization::Stub> personalization =
      taaco::v1::Personalization::NewStub(*personalization_channel);
  taaco::PersonalizationTrainer trainer(
      personalization.get(),
      absl::Seconds(absl::GetFlag(FLAGS_retrain_deadline_s)));
  taaco::RetrainSchedulerOptions options;
  options.quiet_period =
      absl::Milliseconds(absl::GetFlag(FLAGS_retrain_quiet_ms));
  options.max_delay =
      absl::Milliseconds(absl::GetFlag(FLAGS_retrain_max_delay_ms));
  options.concurrency = std::max(1, absl::GetFlag(FLAGS_retrain_concurrency));
  taaco::RetrainScheduler scheduler(
      store->get(),
      [&trainer](const std::string& user_id) { return trainer.Train(user_id); },
      options);
  if (absl::Status status = scheduler.Start(); !status.ok()) {
    return taaco::FailedStart("outbox_load_failed", status);
  }
  taaco::FeedbackIngestService service(store->get(), &scheduler,
                                       personalization.get());
  taaco::ServiceHost host("feedback-ingest");
  (*store)->set_on_corrupt_record([&host] { host.SetStorageHealthy(false); });
  (*store)->set_on_writable(
      [&host](bool writable) { host.SetStorageWritable(writable); });
  host.AddService(&service, "taaco.v1.FeedbackIngest");
  service.set_audit_log(audit_log->get());
  host.set_audit_log(audit_log->get());
  // Retrains waiting on personalization are abandoned at once (they stay
  // in the outbox for the next start).
  const int exit_status =
      taaco::ServeUntilTerminated(host, absl::GetFlag(FLAGS_listen), *security,
                                  [&trainer] { trainer.CancelAll(); });
  trainer.CancelAll();
  return exit_status;
}
