#include "services/feedback_ingest/personalization_trainer.h"

#include <chrono>

#include "common/api/grpc_status.h"
#include "common/client/call_deadline.h"

namespace taaco {

PersonalizationTrainer::PersonalizationTrainer(
    v1::Personalization::StubInterface* personalization,
    absl::Duration deadline)
    : personalization_(personalization), deadline_(deadline) {}

absl::Status PersonalizationTrainer::Train(const std::string& user_id) {
  grpc::ClientContext context;
  context.set_deadline(DeadlineIn(deadline_));
  {
    absl::MutexLock lock(&mutex_);
    if (cancelled_) {
      return absl::UnavailableError("feedback-ingest is shutting down");
    }
    in_flight_.insert(&context);
  }
  v1::TrainRequest request;
  request.set_user_id(user_id);
  request.set_wait(true);
  v1::TrainResponse response;
  const grpc::Status status =
      personalization_->Train(&context, request, &response);
  absl::MutexLock lock(&mutex_);
  in_flight_.erase(&context);
  return FromGrpcStatus(status);
}

void PersonalizationTrainer::CancelAll() {
  absl::MutexLock lock(&mutex_);
  cancelled_ = true;
  for (grpc::ClientContext* context : in_flight_) context->TryCancel();
}

}  // namespace taaco
