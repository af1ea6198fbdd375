// taaco-personalization: every user's model: Predict, Train, model info.
#include <algorithm>
#include <string>

#include "absl/flags/flag.h"
#include "common/client/service_client_flags.h"
#include "common/server/audit_log_flags.h"
#include "common/server/service_host.h"
#include "common/server/service_main.h"
#include "common/storage/sql_database.h"
#include "common/util/allocator_tuning.h"
#include "grpcpp/grpcpp.h"
#include "services/personalization/personalization_service.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50052",
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, db, "var/personalization.db",
          "SQLite file of this service, or a postgresql:// URL that any "
          "number of replicas share (its password from PGPASSFILE or "
          "PGPASSWORD, never in the URL)");
ABSL_FLAG(std::string, scoring_addr, "127.0.0.1:50051",
          "concept-scoring service address");
ABSL_FLAG(std::string, feedback_addr, "127.0.0.1:50053",
          "feedback-ingest service address");
ABSL_FLAG(
    int, max_resident_models, 2000,
    "Users' models kept in memory (LRU); the rest load from SQLite on demand");
ABSL_FLAG(int, training_threads, 1, "Models trained at the same time");
ABSL_FLAG(absl::Duration, settle_after, absl::Minutes(2),
          "After a warm retrain, how long a user gives no feedback before "
          "their model is trained in full on the same feedback (served if it "
          "passes the promotion check); 0 never settles");
ABSL_FLAG(bool, paper_config, false,
          "Train with the paper's configuration (ff 2048, 1700 epochs, the "
          "authors' state handling) instead of the tuned default");
ABSL_FLAG(std::string, config_overrides, "",
          "Model configuration overrides for new trainings, key=value pairs "
          "separated by spaces (e.g. \"max_epochs=10\" for load tests)");
ABSL_FLAG(bool, predict_cache_only, false,
          "Predict never waits for the LLM: uncached scores are estimated");
ABSL_FLAG(int, cold_predict_threads, 4,
          "Threads for Predicts that must fetch scores first (they may wait "
          "on an LLM); warm Predicts never wait for them");
ABSL_FLAG(bool, init_from_prior, true,
          "A user's model starts from the population prior's weights (when "
          "there is one) instead of fresh ones");
ABSL_FLAG(absl::Duration, prior_retrain_interval, absl::Hours(1),
          "How often the population prior is retrained if its contributors' "
          "feedback changed; 0 only on TrainPrior");
ABSL_FLAG(int, prior_max_feedback, 4000,
          "Pooled feedback records per training of the population prior at "
          "most (contributors past it are left out of that training)");
ABSL_FLAG(int, warm_retrain_epochs, 15,
          "Epochs of a warm retrain (after new feedback, from the user's "
          "current model); 0 always retrains from the start");
ABSL_FLAG(int, full_retrain_every, 20,
          "Warm retrains of a user in a row before a full one");
ABSL_FLAG(int, warm_training_states, 64,
          "Users whose training state is kept in memory for a warm retrain");

ABSL_FLAG(double, promotion_tolerance, 0.02,
          "How far a newly trained model's accuracy on the replay of the "
          "user's current feedback may fall below the serving model's and "
          "still serve (it must also make no new prohibited-task error)");
ABSL_FLAG(int, prior_check_contributors, 4,
          "Contributors each left out of a training of the population prior "
          "to judge a new prior against the serving one (0: no guard); each "
          "costs one more training of the prior");
ABSL_FLAG(int, promotion_attempts, 2,
          "Trainings of a new model version, each from another start, until "
          "one passes the promotion check");
ABSL_FLAG(int, model_versions_kept, 5,
          "Stored versions kept per user for rollback (and the serving one)");
ABSL_FLAG(bool, decision_journal, true,
          "Record every answered Predict (ListDecisions, GetDecision, and "
          "corrections of them); false: answers carry no decision_id");
ABSL_FLAG(absl::Duration, decision_retention, absl::Hours(24 * 30),
          "How long a recorded decision is kept");
ABSL_FLAG(int, decisions_per_user, 10000,
          "Recorded decisions kept per user at most (the oldest go first)");
ABSL_FLAG(int, decision_queue, 16384,
          "Decisions waiting to be written at most; past it a Predict's "
          "decision is dropped (taaco_decisions_dropped_total), never the "
          "Predict");

int main(int argc, char** argv) {
  taaco::TuneAllocatorForTraining();
  absl::StatusOr<taaco::ServerSecurityOptions> security =
      taaco::ParseServiceFlags(argc, argv);
  if (!security.ok())
    return taaco::FailedStart("start_failed", security.status());

  const std::string db = absl::GetFlag(FLAGS_db);
  auto store_open_failed = [&db](const absl::Status& status) {
    return taaco::FailedStoreOpen("store_open_failed", db, status);
  };
  absl::StatusOr<std::unique_ptr<taaco::ModelStore>> store =
      taaco::ModelStore::Open(
          db, std::max(1, absl::GetFlag(FLAGS_model_versions_kept)));
  if (!store.ok()) return store_open_failed(store.status());
  absl::StatusOr<std::unique_ptr<taaco::AuditLog>> audit_log =
      taaco::OpenAuditLogFromFlags(db, taaco::ModelStore::Schema(),
                                   "personalization");
  if (!audit_log.ok()) return store_open_failed(audit_log.status());
  std::unique_ptr<taaco::DecisionJournal> journal;
  if (absl::GetFlag(FLAGS_decision_journal)) {
    absl::StatusOr<std::unique_ptr<taaco::SqlDatabase>> journal_db =
        taaco::OpenSqlDatabase(db, taaco::ModelStore::Schema());
    if (!journal_db.ok()) return store_open_failed(journal_db.status());
    taaco::DecisionJournal::Options journal_options;
    journal_options.retention = absl::GetFlag(FLAGS_decision_retention);
    journal_options.per_user_cap =
        std::max(1, absl::GetFlag(FLAGS_decisions_per_user));
    journal_options.queue_capacity =
        static_cast<size_t>(std::max(1, absl::GetFlag(FLAGS_decision_queue)));
    journal = std::make_unique<taaco::DecisionJournal>(*std::move(journal_db),
                                                       journal_options);
  }
  const taaco::ChannelSecurityOptions outgoing =
      taaco::ServiceClientSecurityFromFlags();
  absl::StatusOr<std::shared_ptr<grpc::Channel>> scoring_channel =
      taaco::MakeServiceChannel(absl::GetFlag(FLAGS_scoring_addr), outgoing);
  absl::StatusOr<std::shared_ptr<grpc::Channel>> feedback_channel =
      taaco::MakeServiceChannel(absl::GetFlag(FLAGS_feedback_addr), outgoing);
  for (const auto* channel : {&scoring_channel, &feedback_channel}) {
    if (!channel->ok()) {
      return taaco::FailedStart("start_failed", channel->status());
    }
  }
  auto scoring = taaco::v1::ConceptScoring::NewStub(*scoring_channel);
  auto feedback = taaco::v1::FeedbackIngest::NewStub(*feedback_channel);
  taaco::ServiceHost host("personalization");
  (*store)->set_on_writable(
      [&host](bool writable) { host.SetStorageWritable(writable); });

  taaco::PersonalizationOptions options;
  options.model_config = absl::GetFlag(FLAGS_paper_config)
                             ? taaco::ModelConfig::Paper()
                             : taaco::ModelConfig::Default();
  if (const std::string overrides = absl::GetFlag(FLAGS_config_overrides);
      !overrides.empty()) {
    absl::StatusOr<taaco::ModelConfig> config =
        options.model_config.WithOverrides(overrides);
    if (!config.ok()) {
      return taaco::FailedStart("bad_config_overrides", config.status());
    }
    options.model_config = *config;
  }
  options.max_resident_models = absl::GetFlag(FLAGS_max_resident_models);
  options.training_threads = absl::GetFlag(FLAGS_training_threads);
  options.settle_after =
      std::max(absl::ZeroDuration(), absl::GetFlag(FLAGS_settle_after));
  options.predict_cache_only = absl::GetFlag(FLAGS_predict_cache_only);
  options.cold_predict_threads =
      std::max(1, absl::GetFlag(FLAGS_cold_predict_threads));
  options.training.init_from_prior = absl::GetFlag(FLAGS_init_from_prior);
  options.training.warm_retrain_epochs =
      std::max(0, absl::GetFlag(FLAGS_warm_retrain_epochs));
  options.training.full_retrain_every =
      std::max(0, absl::GetFlag(FLAGS_full_retrain_every));
  options.training.promotion_tolerance =
      std::clamp(absl::GetFlag(FLAGS_promotion_tolerance), 0.0, 1.0);
  options.prior_check_contributors =
      std::max(0, absl::GetFlag(FLAGS_prior_check_contributors));
  options.training.promotion_attempts =
      std::max(1, absl::GetFlag(FLAGS_promotion_attempts));
  options.training.warm_states = static_cast<size_t>(
      std::max(1, absl::GetFlag(FLAGS_warm_training_states)));
  options.prior_max_feedback =
      std::max(1, absl::GetFlag(FLAGS_prior_max_feedback));
  options.prior_retrain_interval = std::max(
      absl::ZeroDuration(), absl::GetFlag(FLAGS_prior_retrain_interval));
  options.on_corrupt_model = [&host](const std::string&) {
    host.SetStorageHealthy(false);
  };
  options.journal = journal.get();
  options.audit_log = audit_log->get();
  taaco::PersonalizationService service(options, store->get(), scoring.get(),
                                        feedback.get());
  host.AddService(&service, "taaco.v1.Personalization");
  host.set_audit_log(audit_log->get());
  return taaco::ServeUntilTerminated(host, absl::GetFlag(FLAGS_listen),
                                     *security);
}
