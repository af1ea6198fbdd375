#ifndef TAACO_COMMON_API_PROTO_CONVERSION_H_
#define TAACO_COMMON_API_PROTO_CONVERSION_H_

#include "absl/status/statusor.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/replay_figures.h"
#include "taaco/v1/common.pb.h"
#include "taaco/v1/feedback_ingest.pb.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {

// Between the wire types (taaco.v1) and the core library's types. FromProto
// fails only on enum values the core has no meaning for (UNSPECIFIED or
// unknown numbers); callers turn that into INVALID_ARGUMENT for their field.
absl::StatusOr<ComponentType> ComponentTypeFromProto(v1::ComponentType type);
v1::ComponentType ComponentTypeToProto(ComponentType type);

absl::StatusOr<Adaptation> AdaptationFromProto(v1::Adaptation adaptation);
v1::Adaptation AdaptationToProto(Adaptation adaptation);

Task TaskFromProto(const v1::Task& task);
v1::Task TaskToProto(const Task& task);

// A promotion check's replay figures.
v1::ReplayFigures ReplayFiguresToProto(const ReplayFigures& figures);

Vocabulary VocabularyFromProto(const v1::Vocabulary& vocabulary);
v1::Vocabulary VocabularyToProto(const Vocabulary& vocabulary);

absl::StatusOr<ConceptPair> ConceptPairFromProto(const v1::ConceptRef& ref);
v1::ConceptRef ConceptPairToProto(const ConceptPair& pair);

// A stored feedback record as the core library's per-task feedback.
absl::StatusOr<TaskFeedback> TaskFeedbackFromProto(
    const v1::Task& task,
    const google::protobuf::RepeatedPtrField<v1::Preference>& preferences);
// The other way, for importing the dataset's JSONL as feedback.
void TaskFeedbackToProto(
    const TaskFeedback& feedback, v1::Task* task,
    google::protobuf::RepeatedPtrField<v1::Preference>* preferences);

}  // namespace taaco

#endif  // TAACO_COMMON_API_PROTO_CONVERSION_H_
