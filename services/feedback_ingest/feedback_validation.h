#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_VALIDATION_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_VALIDATION_H_

#include "absl/status/status.h"
#include "common/api/request_validation.h"
#include "common/core/task_types.h"
#include "taaco/v1/feedback_ingest.pb.h"

namespace taaco {

inline constexpr size_t kMaxTextBytes = 1024;
inline constexpr int kMaxPreferenceLevels = 16;
inline constexpr int kMaxComponentsPerType = 32;
inline constexpr int kMaxNamedPairs = 64;

// Checks a submission against the user's current vocabulary: a known
// adaptation at every level; non-empty action and activity; at least one
// object and one location; conditions that are the user's state variables;
// explanations whose component is one of the task's components of that type
// and whose concept is in the vocabulary or added by this request. Errors are
// INVALID_ARGUMENT and start with the offending field ("preferences[1].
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
