#include "services/feedback_ingest/feedback_batch_plan.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/api/request_validation.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/time_util.h"
#include "services/feedback_ingest/feedback_validation.h"

namespace taaco {
namespace {

v1::Feedback NewRecord(const FeedbackWriteJob& job,
                       const v1::SubmitFeedbackRequest& submission,
                       std::string feedback_id, int64_t sequence,
                       int64_t now_ms) {
  v1::Feedback record;
  record.set_feedback_id(std::move(feedback_id));
  record.set_user_id(job.user_id);
  record.set_client_request_id(submission.client_request_id());
  *record.mutable_task() = submission.task();
  *record.mutable_preferences() = submission.preferences();
  *record.mutable_new_concepts() = submission.new_concepts();
  *record.mutable_received_at() =
      google::protobuf::util::TimeUtil::MillisecondsToTimestamp(now_ms);
  record.set_sequence(sequence);
  record.set_decision_id(job.decision_id);
  return record;
}

JobPlan Refused(absl::Status status) {
  JobPlan plan;
  plan.refused = std::move(status);
  return plan;
}

}  // namespace

std::string SubmissionContent(const v1::Feedback& record) {
  v1::Feedback content;
  content.set_decision_id(record.decision_id());
  *content.mutable_task() = record.task();
  *content.mutable_preferences() = record.preferences();
  *content.mutable_new_concepts() = record.new_concepts();
  std::string out;
  google::protobuf::io::StringOutputStream stream(&out);
  google::protobuf::io::CodedOutputStream coded(&stream);
  coded.SetSerializationDeterministic(true);
  content.SerializeToCodedStream(&coded);
  coded.Trim();
  return out;
}

JobPlan PlanFeedbackJob(const FeedbackWriteJob& job, BatchUserState& user,
                        int64_t now_ms,
                        absl::FunctionRef<std::string()> new_feedback_id) {
  if (!user.readable.ok()) return Refused(user.readable);
  Vocabulary current = job.replace_vocabulary.value_or(user.vocabulary);
  v1::SubmitFeedbackRequest concepts_only;
  for (const v1::ConceptDefinition& definition : job.add_concepts) {
    *concepts_only.add_new_concepts() = definition;
  }
  current = WithNewConcepts(current, concepts_only);
  JobPlan plan;
  plan.bump_retrain =
      job.replace_vocabulary.has_value() || !job.add_concepts.empty();
  int64_t sequence = user.last_sequence;
  absl::flat_hash_map<std::string, StoredSubmission> stored_by_job;
  for (const v1::SubmitFeedbackRequest& raw : job.submissions) {
    // Against the vocabulary it is stored with: nothing another replica
    // or an earlier job changed since can slip between check and write.
    v1::SubmitFeedbackRequest submission;
    if (absl::Status invalid = ValidateFeedback(raw, current, &submission);
        !invalid.ok()) {
      return Refused(std::move(invalid));
    }
    const std::string& request_id = submission.client_request_id();
    const StoredSubmission* known = nullptr;
    if (auto it = stored_by_job.find(request_id); it != stored_by_job.end()) {
      known = &it->second;
    } else if (auto it = user.requests.find(request_id);
               it != user.requests.end()) {
      known = &it->second;
    }
    v1::Feedback record = NewRecord(job, submission, "", sequence + 1, now_ms);
    const std::string content = SubmissionContent(record);
    if (known != nullptr) {
      if (known->content != content) {
        // Acknowledging it as a repeat would drop its content unseen.
        return Refused(absl::AlreadyExistsError(absl::StrCat(
            "client_request_id: \"", request_id,
            "\" was already used for other feedback (", known->feedback_id,
            "); reuse an id only to retry the same submission")));
      }
      StoredSubmission duplicate = *known;
      duplicate.duplicate = true;
      plan.result.submissions.push_back(std::move(duplicate));
      continue;
    }
    if (submission.new_concepts_size() > 0) {
      current = WithNewConcepts(current, submission);
    }
    plan.bump_retrain = true;
    record.set_feedback_id(new_feedback_id());
    ++sequence;
    StoredSubmission stored{record.feedback_id(), sequence, false, content};
    stored_by_job[request_id] = stored;
    plan.result.submissions.push_back(std::move(stored));
    plan.records.push_back(std::move(record));
  }
  // Concepts are only ever appended (or the whole vocabulary replaced), so
  // one with added concepts has more.
  const bool vocabulary_edited =
      job.replace_vocabulary.has_value() ||
      current.TotalConcepts() != user.vocabulary.TotalConcepts();
  if (vocabulary_edited) {
    // Checked here, against what is committed and what the batch's
    // earlier jobs added, so that concurrent additions cannot together
    // pass the limits each passed alone.
    if (absl::Status s = ValidateVocabulary(current, "vocabulary"); !s.ok()) {
      return Refused(InvalidField(
          job.add_concepts.empty() ? "new_concepts" : "definition",
          absl::StrCat("the user's vocabulary would exceed its limits (",
                       s.message(), ")")));
    }
  }
  // Accepted: later jobs see its effect. A user's first change stores the
  // vocabulary as their own.
  const bool vocabulary_changed =
      vocabulary_edited || (plan.bump_retrain && !user.has_own_vocabulary);
  user.vocabulary = current;
  user.vocabulary_changed = user.vocabulary_changed || vocabulary_changed;
  user.has_own_vocabulary = user.has_own_vocabulary || vocabulary_changed;
  user.last_sequence = sequence;
  for (auto& [request_id, stored] : stored_by_job) {
    user.requests[request_id] = std::move(stored);
  }
  plan.result.vocabulary = std::move(current);
  return plan;
}

}  // namespace taaco
