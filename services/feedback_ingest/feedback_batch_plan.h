#ifndef TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_BATCH_PLAN_H_
#define TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_BATCH_PLAN_H_

// The decisions of FeedbackStore's group commit, apart from its SQL: given
// what a batch read of a user, what each job stores, numbers and changes,
// or why it fails alone. Pure: no database, no clock, no randomness (the
// caller passes the time and the ids), so it is tested on its own.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "common/core/domain/task_types.h"
#include "taaco/v1/feedback_ingest.pb.h"

namespace taaco {

// What a client_request_id was stored as.
struct StoredSubmission {
  std::string feedback_id;
  int64_t sequence = 0;
  bool duplicate = false;
  // What was stored under the client_request_id (SubmissionContent), so
  // that a repeat with another body is told apart from a retry.
  std::string content;
};

// One unit of work for the writer, applied in one transaction.
struct FeedbackWriteJob {
  std::string user_id;
  // Replaces the vocabulary first (ImportPersona).
  std::optional<Vocabulary> replace_vocabulary;
  // Adds concepts (AddConcept), then each submission's new_concepts.
  std::vector<v1::ConceptDefinition> add_concepts;
  // Submissions. Each is validated (ValidateFeedback) against the
  // vocabulary it is stored with, under the user's lock, and stored in its
  // canonical form; one invalid submission fails the job.
  std::vector<v1::SubmitFeedbackRequest> submissions;
  // Records the user's consent to contribute to the population prior.
  std::optional<bool> prior_consent;
  // The decision the submissions correct (CorrectDecision): stored with
  // each record, and part of what its client_request_id stands for.
  std::string decision_id;
};

struct FeedbackWriteResult {
  std::vector<StoredSubmission> submissions;
  Vocabulary vocabulary;           // after the job
  int64_t retrain_generation = 0;  // 0 if nothing changed
};

// What a batch knows of one user: read once, under the user's lock, at the
// batch's start, and carried from each job to the next.
struct BatchUserState {
  absl::Status readable = absl::OkStatus();  // DATA_LOSS: corrupt vocabulary
  Vocabulary vocabulary;
  // False while the user has the factory vocabulary (no row of their own).
  bool has_own_vocabulary = true;
  // The batch must store the vocabulary as the user's own.
  bool vocabulary_changed = false;
  int64_t stored_last_sequence = 0;
  int64_t last_sequence = 0;
  // Of the client_request_ids the batch names, those stored before the
  // batch or by one of its jobs.
  absl::flat_hash_map<std::string, StoredSubmission> requests;
};

// What one job adds to its batch.
struct JobPlan {
  // Not OK: the job fails alone with this, and nothing of it is planned.
  absl::Status refused = absl::OkStatus();
  // New records, numbered, to insert.
  std::vector<v1::Feedback> records;
  // The job changed something: it queues one retrain generation.
  bool bump_retrain = false;
  // The job's answer, but for retrain_generation (known after the write).
  FeedbackWriteResult result;
};

// The content a client_request_id stands for: the feedback's own fields,
// as validated (normalized), in one comparable string.
std::string SubmissionContent(const v1::Feedback& record);

// Plans `job` against `user` at time `now_ms`; an accepted job's effect is
// carried in `user` for the batch's later jobs, a refused one leaves it as
// it was. `new_feedback_id` names each new record.
JobPlan PlanFeedbackJob(const FeedbackWriteJob& job, BatchUserState& user,
                        int64_t now_ms,
                        absl::FunctionRef<std::string()> new_feedback_id);

}  // namespace taaco

#endif  // TAACO_SERVICES_FEEDBACK_INGEST_FEEDBACK_BATCH_PLAN_H_
