#include "common/api/proto_conversion.h"

#include "absl/strings/str_cat.h"

namespace taaco {

absl::StatusOr<ComponentType> ComponentTypeFromProto(v1::ComponentType type) {
  switch (type) {
    case v1::COMPONENT_TYPE_ACTION:
      return ComponentType::kAction;
    case v1::COMPONENT_TYPE_ACTIVITY:
      return ComponentType::kActivity;
    case v1::COMPONENT_TYPE_OBJECT:
      return ComponentType::kObject;
    case v1::COMPONENT_TYPE_LOCATION:
      return ComponentType::kLocation;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("unknown component type ", static_cast<int>(type)));
  }
}

v1::ComponentType ComponentTypeToProto(ComponentType type) {
  return static_cast<v1::ComponentType>(static_cast<int>(type) + 1);
}

absl::StatusOr<Adaptation> AdaptationFromProto(v1::Adaptation adaptation) {
  switch (adaptation) {
    case v1::ADAPTATION_DO_NOW:
      return Adaptation::kDoNow;
    case v1::ADAPTATION_DO_LATER:
      return Adaptation::kDoLater;
    case v1::ADAPTATION_REMIND:
      return Adaptation::kRemind;
    case v1::ADAPTATION_NO_ACTION:
      return Adaptation::kNoAction;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("unknown adaptation ", static_cast<int>(adaptation)));
  }
}

v1::Adaptation AdaptationToProto(Adaptation adaptation) {
  return static_cast<v1::Adaptation>(static_cast<int>(adaptation) + 1);
}

Task TaskFromProto(const v1::Task& task) {
  Task out;
  out.action = task.action();
  out.activity = task.activity();
  out.objects.assign(task.objects().begin(), task.objects().end());
  out.locations.assign(task.locations().begin(), task.locations().end());
  return out;
}

v1::Task TaskToProto(const Task& task) {
  v1::Task out;
  out.set_action(task.action);
  out.set_activity(task.activity);
  for (const std::string& object : task.objects) out.add_objects(object);
  for (const std::string& location : task.locations)
    out.add_locations(location);
  return out;
}

Vocabulary VocabularyFromProto(const v1::Vocabulary& vocabulary) {
  Vocabulary out;
  auto copy = [](const auto& field, std::vector<std::string>& into) {
    into.assign(field.begin(), field.end());
  };
  copy(vocabulary.action_concepts(), out.concepts[0]);
  copy(vocabulary.activity_concepts(), out.concepts[1]);
  copy(vocabulary.object_concepts(), out.concepts[2]);
  copy(vocabulary.location_concepts(), out.concepts[3]);
  copy(vocabulary.state_variables(), out.state_variables);
  return out;
}

v1::Vocabulary VocabularyToProto(const Vocabulary& vocabulary) {
  v1::Vocabulary out;
  for (const std::string& c : vocabulary.concepts[0])
    out.add_action_concepts(c);
  for (const std::string& c : vocabulary.concepts[1])
    out.add_activity_concepts(c);
  for (const std::string& c : vocabulary.concepts[2])
    out.add_object_concepts(c);
  for (const std::string& c : vocabulary.concepts[3])
    out.add_location_concepts(c);
  for (const std::string& s : vocabulary.state_variables)
    out.add_state_variables(s);
  return out;
}

absl::StatusOr<ConceptPair> ConceptPairFromProto(const v1::ConceptRef& ref) {
  absl::StatusOr<ComponentType> type =
      ComponentTypeFromProto(ref.component_type());
  if (!type.ok()) return type.status();
  return ConceptPair{*type, ref.component(), ref.concept_text()};
}

v1::ConceptRef ConceptPairToProto(const ConceptPair& pair) {
  v1::ConceptRef out;
  out.set_component_type(ComponentTypeToProto(pair.type));
  out.set_component(pair.item);
  out.set_concept_text(pair.concept_text);
  return out;
}

absl::StatusOr<TaskFeedback> TaskFeedbackFromProto(
    const v1::Task& task,
    const google::protobuf::RepeatedPtrField<v1::Preference>& preferences) {
  TaskFeedback out;
  out.task = TaskFromProto(task);
  for (const v1::Preference& preference : preferences) {
    PreferenceLevel level;
    absl::StatusOr<Adaptation> adaptation =
        AdaptationFromProto(preference.adaptation());
    if (!adaptation.ok()) return adaptation.status();
    level.adaptation = *adaptation;
    level.conditions.assign(preference.conditions().begin(),
                            preference.conditions().end());
    for (const v1::ConceptRef& ref : preference.explanations()) {
      absl::StatusOr<ConceptPair> pair = ConceptPairFromProto(ref);
      if (!pair.ok()) return pair.status();
      level.explanations.push_back(*std::move(pair));
    }
    for (const v1::ConceptRef& ref : preference.opposing_explanations()) {
      absl::StatusOr<ConceptPair> pair = ConceptPairFromProto(ref);
      if (!pair.ok()) return pair.status();
      level.opposing_explanations.push_back(*std::move(pair));
    }
    out.levels.push_back(std::move(level));
  }
  return out;
}

void TaskFeedbackToProto(
    const TaskFeedback& feedback, v1::Task* task,
    google::protobuf::RepeatedPtrField<v1::Preference>* preferences) {
  *task = TaskToProto(feedback.task);
  for (const PreferenceLevel& level : feedback.levels) {
    v1::Preference* preference = preferences->Add();
    preference->set_adaptation(AdaptationToProto(level.adaptation));
    for (const std::string& condition : level.conditions) {
      preference->add_conditions(condition);
    }
    for (const ConceptPair& pair : level.explanations) {
      *preference->add_explanations() = ConceptPairToProto(pair);
    }
    for (const ConceptPair& pair : level.opposing_explanations) {
      *preference->add_opposing_explanations() = ConceptPairToProto(pair);
    }
  }
}

v1::ReplayFigures ReplayFiguresToProto(const ReplayFigures& figures) {
  v1::ReplayFigures proto;
  proto.set_points(figures.points);
  proto.set_accuracy(figures.accuracy());
  proto.set_prohibited_errors(figures.prohibited);
  return proto;
}

}  // namespace taaco
