#include "common/core/domain/task_types.h"

#include "absl/strings/str_cat.h"
#include "common/util/text_normalization.h"

namespace taaco {

absl::string_view ComponentTypeName(ComponentType type) {
  switch (type) {
    case ComponentType::kAction:
      return "action";
    case ComponentType::kActivity:
      return "activity";
    case ComponentType::kObject:
      return "object";
    case ComponentType::kLocation:
      return "location";
  }
  return "unknown";
}

absl::StatusOr<ComponentType> ParseComponentType(absl::string_view name) {
  const std::string normalized = NormalizeText(name);
  for (ComponentType type : kAllComponentTypes) {
    if (normalized == ComponentTypeName(type)) return type;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown component type \"", name,
                   "\" (expected action, activity, object or location)"));
}

absl::string_view AdaptationName(Adaptation adaptation) {
  switch (adaptation) {
    case Adaptation::kDoNow:
      return "do_now";
    case Adaptation::kDoLater:
      return "do_later";
    case Adaptation::kRemind:
      return "remind";
    case Adaptation::kNoAction:
      return "no_action";
  }
  return "unknown";
}

absl::StatusOr<Adaptation> ParseAdaptation(absl::string_view name) {
  std::string normalized = NormalizeText(name);
  for (char& c : normalized) {
    if (c == ' ') c = '_';
  }
  for (int i = 0; i < kNumAdaptations; ++i) {
    const auto adaptation = static_cast<Adaptation>(i);
    if (normalized == AdaptationName(adaptation)) return adaptation;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown adaptation \"", name,
                   "\" (expected do_now, do_later, remind or no_action)"));
}

absl::Span<const std::string> Task::Items(ComponentType type) const {
  switch (type) {
    case ComponentType::kAction:
      return absl::MakeConstSpan(&action, 1);
    case ComponentType::kActivity:
      return absl::MakeConstSpan(&activity, 1);
    case ComponentType::kObject:
      return objects;
    case ComponentType::kLocation:
      return locations;
  }
  return {};
}

int Vocabulary::StateIndex(absl::string_view name) const {
  const std::string normalized = NormalizeText(name);
  for (size_t i = 0; i < state_variables.size(); ++i) {
    if (NormalizeText(state_variables[i]) == normalized)
      return static_cast<int>(i);
  }
  return -1;
}

int Vocabulary::ConceptIndex(ComponentType type,
                             absl::string_view concept_text) const {
  const std::string normalized = NormalizeText(concept_text);
  const auto& list = ConceptsOf(type);
  for (size_t i = 0; i < list.size(); ++i) {
    if (NormalizeText(list[i]) == normalized) return static_cast<int>(i);
  }
  return -1;
}

int Vocabulary::TotalConcepts() const {
  int total = 0;
  for (const auto& list : concepts) total += static_cast<int>(list.size());
  return total;
}

std::vector<StateConflict> DefaultStateConflicts() {
  return {{"user is asleep", "guests are present"},
          {"user is asleep", "user is in a rush"},
          {"user is injured or disabled", "user is in a rush"}};
}

}  // namespace taaco
