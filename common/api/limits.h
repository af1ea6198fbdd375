#ifndef TAACO_COMMON_API_LIMITS_H_
#define TAACO_COMMON_API_LIMITS_H_

#include <cstddef>
#include <cstdint>

// Every limit a request to a TAACo service is held to, in one table (the
// README's API section lists them). A request over one is refused with
// INVALID_ARGUMENT naming the field, before any work proportional to it.
// Together they bound what one call can cost: the largest legal Predict is
// a few milliseconds of arithmetic and a few megabytes of scratch.
namespace taaco::limits {

// Ids: user, client request, feedback.
inline constexpr size_t kIdBytes = 256;
// Any one text: a task's action, activity, objects and locations, a
// concept, a state variable or condition, a scorer's name.
inline constexpr size_t kTextBytes = 1024;
// Objects, and locations, of one task; each distinct (compared normalized).
inline constexpr int kItemsPerComponentType = 32;
// Tokens of one prediction: <OUT>, one per (item, concept of its type) of
// the task under the user's vocabulary, one per state variable. The
// dataset's tasks need at most 61 under their persona's vocabulary and
// 160 under the factory one.
inline constexpr int kTokensPerPredict = 1024;
// The same summed over a PredictBatch's items.
inline constexpr int kTokensPerBatch = 16384;
inline constexpr int kBatchItems = 256;
// Explanations asked per prediction (num_explanations).
inline constexpr int kExplanations = 32;
// SuggestQuestions: candidate tasks (kBatchItems), questions asked for, and
// predictions made in all (each candidate in 1 + state variables
// situations): a few hundred milliseconds of arithmetic at most.
inline constexpr int kQuestions = 32;
inline constexpr int kQuestionPredictions = 4096;
// Preference levels of one piece of feedback.
inline constexpr int kPreferenceLevels = 16;
// Conditions of one level; each distinct.
inline constexpr int kConditionsPerLevel = 16;
// Explanations, and opposing explanations, of one level.
inline constexpr int kExplanationsPerLevel = 64;
// Concepts one request adds (new_concepts).
inline constexpr int kNewConceptsPerRequest = 16;
// Concepts of a user's vocabulary, all component types together.
inline constexpr int kConceptsPerVocabulary = 256;
// State variables of a user's vocabulary, and of one world state.
inline constexpr int kStateVariables = 64;
// One piece of feedback as stored (its serialized SubmitFeedbackRequest).
inline constexpr size_t kFeedbackBytes = size_t{256} << 10;
// Records per ListFeedback page, and bytes a page may hold (at least one
// record always fits): a page always fits the callers' channels
// (kMessageBytes), so a long history never becomes unreadable.
inline constexpr int kFeedbackPageSize = 1000;
inline constexpr size_t kFeedbackPageBytes = size_t{4} << 20;
// User ids per ListPriorContributors page.
inline constexpr int kContributorPageSize = 1000;
// ListDecisions, ListAuditEvents: entries per page.
inline constexpr int kDecisionPageSize = 1000;
inline constexpr int kAuditPageSize = 1000;
// ListCorrections: decision ids per request.
inline constexpr int kCorrectionQueries = 1000;
// Queries of one Score call, texts of one Embed call.
inline constexpr int kScoreQueries = 1024;
// Records of one ImportScores call.
inline constexpr int kImportScoresRecords = 20000;
// Tasks of one ImportPersona call.
inline constexpr int kImportPersonaTasks = 1000;
// A Predict request: the largest legal one (an id, 66 texts of a task and
// 64 state variables at their limits) is about 134 kB serialized. A larger
// one is refused unread, where the port would take kMessageBytes.
inline constexpr size_t kPredictRequestBytes = size_t{256} << 10;
// Requests made of ids, flags, a page and a time range (every method that
// takes nothing larger: the model, decision, consent, vocabulary and audit
// methods, ListFeedback, GetFeedback, DeleteFeedback, DeleteUser,
// AddConcept, GetStats): the largest legal one is under 4 kB
// (request_limits_test). A larger one is refused unread.
inline constexpr size_t kSmallRequestBytes = size_t{16} << 10;
// SubmitFeedback and CorrectDecision: one piece of feedback, which is
// refused over kFeedbackBytes once normalized; four times that leaves room
// for the spacing and spelling normalization removes.
inline constexpr size_t kFeedbackRequestBytes = 4 * kFeedbackBytes;
// ListCorrections: kCorrectionQueries decision ids, about 260 kB at most.
inline constexpr size_t kListCorrectionsRequestBytes = size_t{512} << 10;
// A whole request or response on any channel, server and client side
// (the largest requests: ImportScores, ImportPersona, Score, Embed,
// PredictBatch, SuggestQuestions).
inline constexpr size_t kMessageBytes = size_t{16} << 20;

}  // namespace taaco::limits

#endif  // TAACO_COMMON_API_LIMITS_H_
