#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_INGEST_SERVICE_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_INGEST_SERVICE_H_

#include <memory>

#include "common/audit/audit_log.h"
#include "common/metrics/scrape_time_metrics.h"
#include "common/server/authorized_service.h"
#include "common/server/size_limited_sync_method.h"
#include "services/feedback_ingest/feedback_store.h"
#include "services/feedback_ingest/retrain_scheduler.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

namespace taaco {

// The caregiver-facing service: validates feedback, stores it durably, and
// has the user's model retrained (debounced, via the outbox).
class FeedbackIngestService final
    : public WithRequestSizeLimits<v1::FeedbackIngest::Service>,
      public AuthorizedService {
 public:
  // `personalization` may be null (no model deletion on DeleteUser beyond the
  // queued retrain).
  FeedbackIngestService(FeedbackStore* store, RetrainScheduler* scheduler,
                        v1::Personalization::StubInterface* personalization);

  grpc::Status SubmitFeedback(grpc::ServerContext* context,
                              const v1::SubmitFeedbackRequest* request,
                              v1::SubmitFeedbackResponse* response) override;
  grpc::Status ListFeedback(grpc::ServerContext* context,
                            const v1::ListFeedbackRequest* request,
                            v1::ListFeedbackResponse* response) override;
  grpc::Status GetFeedback(grpc::ServerContext* context,
                           const v1::GetFeedbackRequest* request,
                           v1::Feedback* response) override;
  grpc::Status DeleteFeedback(grpc::ServerContext* context,
                              const v1::DeleteFeedbackRequest* request,
                              v1::DeleteFeedbackResponse* response) override;
  grpc::Status DeleteUser(grpc::ServerContext* context,
                          const v1::DeleteUserRequest* request,
                          v1::DeleteUserResponse* response) override;
  grpc::Status AddConcept(grpc::ServerContext* context,
                          const v1::AddConceptRequest* request,
                          v1::Vocabulary* response) override;
  grpc::Status GetVocabulary(grpc::ServerContext* context,
                             const v1::GetVocabularyRequest* request,
                             v1::Vocabulary* response) override;
  grpc::Status ImportPersona(grpc::ServerContext* context,
                             const v1::ImportPersonaRequest* request,
                             v1::ImportPersonaResponse* response) override;
  grpc::Status SetPriorConsent(grpc::ServerContext* context,
                               const v1::SetPriorConsentRequest* request,
                               v1::PriorConsent* response) override;
  grpc::Status GetPriorConsent(grpc::ServerContext* context,
                               const v1::GetPriorConsentRequest* request,
                               v1::PriorConsent* response) override;
  grpc::Status ListPriorContributors(
      grpc::ServerContext* context,
      const v1::ListPriorContributorsRequest* request,
      v1::ListPriorContributorsResponse* response) override;
  grpc::Status CorrectDecision(grpc::ServerContext* context,
                               const v1::CorrectDecisionRequest* request,
                               v1::SubmitFeedbackResponse* response) override;
  grpc::Status ListCorrections(grpc::ServerContext* context,
                               const v1::ListCorrectionsRequest* request,
                               v1::ListCorrectionsResponse* response) override;
  grpc::Status ListAuditEvents(grpc::ServerContext* context,
                               const v1::ListAuditEventsRequest* request,
                               v1::ListAuditEventsResponse* response) override;

  // This service's audit log, for ListAuditEvents; set before serving.
  void set_audit_log(AuditLog* log) { audit_log_ = log; }

 private:
  // Commits the job and, if it changed anything, queues the user's retrain.
  absl::StatusOr<FeedbackStore::WriteResult> WriteAndScheduleRetrain(
      FeedbackStore::WriteJob job);
  // The user's consent as stored, into `response`.
  absl::Status ReadPriorConsent(const std::string& user_id,
                                v1::PriorConsent* response);

  FeedbackStore* store_;
  RetrainScheduler* scheduler_;
  v1::Personalization::StubInterface* personalization_;
  AuditLog* audit_log_ = nullptr;
  metrics::ScrapeTimeMetrics::Handle outbox_metric_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_INGEST_SERVICE_H_
