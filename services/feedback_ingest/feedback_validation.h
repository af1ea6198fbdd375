#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_VALIDATION_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_VALIDATION_H_

#include "absl/status/status.h"
#include "common/api/request_validation.h"
#include "common/core/domain/task_types.h"
#include "taaco/v1/feedback_ingest.pb.h"

namespace taaco {

// Checks a submission against the user's current vocabulary (itself within
// ValidateVocabulary's limits) and the limits
// (common/api/limits.h): a known adaptation at every level; a valid task
// (common/api/request_validation.h); distinct conditions that are the
// user's state variables; explanations whose component is one of the
// task's components of that type and whose concept is in the vocabulary or
// added by this request; a vocabulary within its limits once the request's
// new concepts are added; at most limits::kFeedbackBytes in all. Errors
// are INVALID_ARGUMENT and start with the offending field ("preferences[1].
// explanations[0].concept_text: ..."). On success `canonical` holds the
// request with texts trimmed and explanation texts spelled as in the task
// and the vocabulary, so that training matches them exactly.
absl::Status ValidateFeedback(const v1::SubmitFeedbackRequest& request,
                              const Vocabulary& vocabulary,
                              v1::SubmitFeedbackRequest* canonical);

// The vocabulary after adding the request's new concepts (duplicates of
// existing concepts, compared normalized, are ignored).
Vocabulary WithNewConcepts(const Vocabulary& vocabulary,
                           const v1::SubmitFeedbackRequest& request);

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_VALIDATION_H_
