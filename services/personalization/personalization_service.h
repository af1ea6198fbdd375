#ifndef TAACO_SERVICES_PERSONALIZATION_PERSONALIZATION_SERVICE_H_
#define TAACO_SERVICES_PERSONALIZATION_PERSONALIZATION_SERVICE_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/audit/audit_log.h"
#include "common/core/model/model_config.h"
#include "common/metrics/scrape_time_metrics.h"
#include "common/server/authorized_service.h"
#include "common/server/size_limited_sync_method.h"
#include "common/util/periodic_task.h"
#include "common/util/worker_pool.h"
#include "services/personalization/decision_journal.h"
#include "services/personalization/model_registry.h"
#include "services/personalization/model_store.h"
#include "services/personalization/population_prior.h"
#include "services/personalization/remote_training_sources.h"
#include "services/personalization/score_fetcher.h"
#include "services/personalization/training_queue.h"
#include "services/personalization/user_model_training.h"
#include "taaco/v1/concept_scoring.grpc.pb.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

namespace taaco {

struct PersonalizationOptions {
  ModelConfig model_config = ModelConfig::Default();
  // How user models start and retrain (config is model_config).
  UserModelTraining::Options training;
  // The population prior: pooled feedback at most per training, and how
  // often it is retrained when its contributors' feedback changed (0: only
  // by TrainPrior).
  int prior_max_feedback = 4000;
  // The prior's guard: contributors left out in turn (PopulationPrior).
  int prior_check_contributors = 4;
  absl::Duration prior_retrain_interval = absl::Hours(1);
  size_t max_resident_models = 2000;
  int training_threads = 1;
  // After a warm retrain, how long without new feedback before the user's
  // model is trained in full (TrainingQueue); 0: never.
  absl::Duration settle_after = absl::ZeroDuration();
  // Predict asks concept-scoring for cached scores only (misses estimated),
  // so a robot never waits for an LLM.
  bool predict_cache_only = false;
  // Threads for Predicts whose scores are not all local yet (they wait on
  // concept-scoring, maybe on an LLM): the most such Predicts in progress.
  int cold_predict_threads = 4;
  absl::Duration scoring_deadline = absl::Seconds(10);
  absl::Duration training_scoring_deadline = absl::Seconds(120);
  // Called when a stored model cannot be loaded (health reports it).
  std::function<void(const std::string& user_id)> on_corrupt_model;
  // Where answered Predicts are recorded; null: nowhere (no decision ids,
  // and the decision RPCs answer FAILED_PRECONDITION).
  DecisionJournal* journal = nullptr;
  // This service's audit log, for ListAuditEvents; may be null.
  AuditLog* audit_log = nullptr;
  // How long ListDecisions and GetDecision wait for feedback-ingest to say
  // which decisions were corrected.
  absl::Duration corrections_deadline = absl::Seconds(5);
};

// Hosts every user's model. Feedback is read from feedback-ingest (the
// single owner of feedback), scores and embeddings from concept-scoring;
// models live in this service's own SQLite file.
// Predict is served with gRPC's callback API: a warm Predict (every score
// local) runs on the thread that read the request, with no hand-off to a
// pool thread, which halves the CPU it costs; one that must fetch scores
// goes to a pool, so that a slow LLM never holds up warm ones.
class PersonalizationService final
    : public WithRequestSizeLimits<
          v1::Personalization::WithCallbackMethod_Predict<
              v1::Personalization::Service>>,
      public AuthorizedService {
 public:
  PersonalizationService(PersonalizationOptions options, ModelStore* store,
                         v1::ConceptScoring::StubInterface* scoring,
                         v1::FeedbackIngest::StubInterface* feedback);

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context,
                                    const v1::PredictRequest* request,
                                    v1::PredictResponse* response) override;
  grpc::Status PredictBatch(grpc::ServerContext* context,
                            const v1::PredictBatchRequest* request,
                            v1::PredictBatchResponse* response) override;
  grpc::Status Train(grpc::ServerContext* context,
                     const v1::TrainRequest* request,
                     v1::TrainResponse* response) override;
  grpc::Status GetModelInfo(grpc::ServerContext* context,
                            const v1::GetModelInfoRequest* request,
                            v1::ModelInfo* response) override;
  grpc::Status DeleteModel(grpc::ServerContext* context,
                           const v1::DeleteModelRequest* request,
                           v1::DeleteModelResponse* response) override;
  grpc::Status RollbackModel(grpc::ServerContext* context,
                             const v1::RollbackModelRequest* request,
                             v1::ModelInfo* response) override;
  grpc::Status UnpinModel(grpc::ServerContext* context,
                          const v1::UnpinModelRequest* request,
                          v1::ModelInfo* response) override;
  grpc::Status TrainPrior(grpc::ServerContext* context,
                          const v1::TrainPriorRequest* request,
                          v1::TrainResponse* response) override;
  grpc::Status SuggestQuestions(
      grpc::ServerContext* context, const v1::SuggestQuestionsRequest* request,
      v1::SuggestQuestionsResponse* response) override;
  grpc::Status ListDecisions(grpc::ServerContext* context,
                             const v1::ListDecisionsRequest* request,
                             v1::ListDecisionsResponse* response) override;
  grpc::Status GetDecision(grpc::ServerContext* context,
                           const v1::GetDecisionRequest* request,
                           v1::Decision* response) override;
  grpc::Status DeleteDecisions(grpc::ServerContext* context,
                               const v1::DeleteDecisionsRequest* request,
                               v1::DeleteDecisionsResponse* response) override;
  grpc::Status ListAuditEvents(grpc::ServerContext* context,
                               const v1::ListAuditEventsRequest* request,
                               v1::ListAuditEventsResponse* response) override;

 private:
  // The model that answers a user: their own, else the population prior.
  struct ModelChoice {
    std::shared_ptr<const ServingModel> serving;
    v1::ModelSource source = v1::MODEL_SOURCE_USER;
  };
  absl::StatusOr<ModelChoice> ModelFor(const std::string& user_id);
  struct PendingPredict;
  // Validates the request, finds the model, then PreparePredict.
  absl::Status StartPredict(const v1::PredictRequest& request,
                            PendingPredict& predict);
  // Reads the state and the task and looks up the scores that are local.
  absl::Status PreparePredict(const ModelChoice& choice, const v1::Task& task,
                              const v1::WorldState& state, int num_explanations,
                              double confidence_floor,
                              const std::string& field_prefix,
                              PendingPredict& predict);
  // The request's state as the model's vector; INVALID_ARGUMENT names the
  // field (after `field_prefix`).
  static absl::Status ParseState(const ServingModel& serving,
                                 const v1::WorldState& state_proto,
                                 const std::string& field_prefix,
                                 std::vector<StateValue>& state);
  // Runs the model (every score fetched) and fills the response.
  static absl::Status Answer(const PendingPredict& predict,
                             v1::PredictResponse* response);
  // Records an answered Predict in the journal and, if it was queued,
  // gives the response its decision_id.
  void RecordDecision(const std::string& user_id,
                      const std::string& caller_subject, const v1::Task& task,
                      const v1::WorldState& state,
                      v1::PredictResponse* response);
  // Fills each decision's correction_feedback_ids from feedback-ingest;
  // without it, marks them corrections_unknown.
  absl::Status AddCorrections(const std::string& user_id,
                              std::vector<v1::Decision*> decisions);
  absl::Status CheckJournal() const;
  // Counts a user training's promotion or rejection and audits it (the
  // prior's too, as ModelStore::kPriorOwner).
  void NotePromotion(const std::string& user_id,
                     const TrainingOutcome& outcome);
  // GetModelInfo's answer.
  absl::Status FillModelInfo(const std::string& user_id,
                             v1::ModelInfo* response);

  PersonalizationOptions options_;
  ModelStore* store_;
  v1::FeedbackIngest::StubInterface* feedback_;
  ScoreFetcher predict_scores_;
  ModelRegistry registry_;
  // Held while a model is stored and installed, and while one is deleted,
  // so that a deletion and a training's end never interleave.
  absl::Mutex install_mutex_;
  RemoteFeedbackSource feedback_source_;
  RemoteScoreSource training_score_source_;
  PopulationPrior prior_;
  UserModelTraining user_training_;
  TrainingQueue training_;
  // The prior's own queue: a long pooled training never holds up users'.
  TrainingQueue prior_training_;
  // Schedules the prior's training every prior_retrain_interval (after
  // the queues, so that it stops first).
  std::unique_ptr<PeriodicTask> prior_schedule_;
  // Last, so that it is destroyed first: its queued Predicts still use the
  // members above.
  WorkerPool cold_predicts_;
  std::vector<metrics::ScrapeTimeMetrics::Handle> scrape_metrics_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_PERSONALIZATION_SERVICE_H_
