#ifndef TAACO_COMMON_API_REQUEST_VALIDATION_H_
#define TAACO_COMMON_API_REQUEST_VALIDATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/api/limits.h"
#include "common/core/domain/task_types.h"
#include "google/protobuf/timestamp.pb.h"
#include "taaco/v1/common.pb.h"
#include "taaco/v1/concept_scoring.pb.h"

namespace taaco {

// The checks every service applies to what callers send, against the
// table in limits.h. Each error is INVALID_ARGUMENT and its message starts
// with the field's path, e.g. "items[2].task.objects[3]: ..."; `field`
// and `prefix` arguments are that path (a prefix ends in '.' or is empty).
// Paths are built only on failure: these run on every Predict.

// "<field>: <problem>".
absl::Status InvalidField(absl::string_view field, absl::string_view problem);

// A user, request or record id: non-empty, at most limits::kIdBytes, no
// control characters.
absl::Status ValidateId(absl::string_view id, absl::string_view field);

// A text: at most limits::kTextBytes, not blank.
absl::Status ValidateText(absl::string_view text, absl::string_view field);

// A task: action and activity; 1 to limits::kItemsPerComponentType objects
// and locations, none listed twice (compared normalized, as tokens are).
// Errors name the task's own field ("task", "items[3].task") followed by
// the part ("task.objects[1]").
absl::Status ValidateTask(const v1::Task& task, absl::string_view field);

// A world state's shape: at most limits::kStateVariables variables with
// valid names. Whether the names are the user's is the model's business.
absl::Status ValidateWorldState(const v1::WorldState& state,
                                absl::string_view prefix);

// A vocabulary: at most limits::kConceptsPerVocabulary concepts and
// limits::kStateVariables state variables, each a valid text, none twice
// within its kind (compared normalized).
absl::Status ValidateVocabulary(const Vocabulary& vocabulary,
                                absl::string_view field);

// num_explanations: 0 (meaning 1) to limits::kExplanations.
absl::Status ValidateNumExplanations(int num_explanations,
                                     absl::string_view field);

// confidence_floor: a number in [0, 1] (NaN is refused).
absl::Status ValidateConfidenceFloor(double floor, absl::string_view field);

// A page size: 0 means `default_size`, else 1 to `max_size`.
absl::StatusOr<int> ValidatePageSize(int page_size, int default_size,
                                     int max_size, absl::string_view field);

// [start, end) in Unix milliseconds from optional timestamps (unset: open);
// INVALID_ARGUMENT naming start_time or end_time for a timestamp out of
// protobuf's range or an end not after the start.
struct TimeRangeMillis {
  int64_t start_unix_ms;
  int64_t end_unix_ms;
};
absl::StatusOr<TimeRangeMillis> ValidateTimeRange(
    const google::protobuf::Timestamp* start,
    const google::protobuf::Timestamp* end);

// A Score request's queries: 1 to limits::kScoreQueries, each with a known
// component type and valid texts; the pairs come back normalized, in order.
absl::StatusOr<std::vector<ConceptPair>> ValidateScoreQueries(
    const google::protobuf::RepeatedPtrField<v1::ScoreQuery>& queries);

// An Embed request's texts: 1 to limits::kScoreQueries valid texts.
absl::Status ValidateEmbedTexts(
    const google::protobuf::RepeatedPtrField<std::string>& texts);

// An ImportScores request's records: 1 to limits::kImportScoresRecords,
// each with a known component type, valid texts and a 1-10 rating; the
// pairs come back normalized, in order.
absl::StatusOr<std::vector<ConceptPair>> ValidateScoreRecords(
    const google::protobuf::RepeatedPtrField<v1::ScoreRecord>& records);

// The tokens a prediction of `task` costs under `vocabulary` (see
// limits::kTokensPerPredict), computed from counts alone.
int64_t PredictionTokens(const v1::Task& task, const Vocabulary& vocabulary);

}  // namespace taaco

#endif  // TAACO_COMMON_API_REQUEST_VALIDATION_H_
