#ifndef TAACO_COMMON_CORE_DOMAIN_TASK_TYPES_H_
#define TAACO_COMMON_CORE_DOMAIN_TASK_TYPES_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"

namespace taaco {

// Component types in a fixed order; the index is used for embeddings.
enum class ComponentType : int {
  kAction = 0,
  kActivity = 1,
  kObject = 2,
  kLocation = 3
};
inline constexpr int kNumComponentTypes = 4;
inline constexpr std::array<ComponentType, kNumComponentTypes>
    kAllComponentTypes = {ComponentType::kAction, ComponentType::kActivity,
                          ComponentType::kObject, ComponentType::kLocation};

// "action", "activity", "object", "location".
absl::string_view ComponentTypeName(ComponentType type);
absl::StatusOr<ComponentType> ParseComponentType(absl::string_view name);

// The model's output classes, in the order of its logits.
enum class Adaptation : int {
  kDoNow = 0,
  kDoLater = 1,
  kRemind = 2,
  kNoAction = 3
};
inline constexpr int kNumAdaptations = 4;

// "do_now", "do_later", "remind", "no_action".
absl::string_view AdaptationName(Adaptation adaptation);
// Accepts the dataset's spellings too ("do now", "no action").
absl::StatusOr<Adaptation> ParseAdaptation(absl::string_view name);

// A household task in free text.
struct Task {
  std::string action;
  std::string activity;
  std::vector<std::string> objects;
  std::vector<std::string> locations;

  // The items of one component type (a single one for action and
  // activity), without copying them.
  absl::Span<const std::string> Items(ComponentType type) const;
};

// A (component, concept) pair, e.g. (object, "knife", "can easily hurt ...").
struct ConceptPair {
  ComponentType type = ComponentType::kAction;
  std::string item;
  std::string concept_text;

  bool operator==(const ConceptPair&) const = default;
};

// One level of a task's preferences: applies when any condition holds, or
// is the default when it has none.
struct PreferenceLevel {
  Adaptation adaptation = Adaptation::kDoNow;
  std::vector<std::string> conditions;
  std::vector<ConceptPair> explanations;
  std::vector<ConceptPair> opposing_explanations;
};

// What a person said about one task.
struct TaskFeedback {
  Task task;
  std::vector<PreferenceLevel> levels;
};

// A person's concept phrases per component type and their state variables.
struct Vocabulary {
  std::array<std::vector<std::string>, kNumComponentTypes> concepts;
  std::vector<std::string> state_variables;

  const std::vector<std::string>& ConceptsOf(ComponentType type) const {
    return concepts[static_cast<int>(type)];
  }
  // Index of a state variable, or -1.
  int StateIndex(absl::string_view name) const;
  // Index of a concept of `type`, or -1.
  int ConceptIndex(ComponentType type, absl::string_view concept_text) const;
  int TotalConcepts() const;

  friend bool operator==(const Vocabulary&, const Vocabulary&) = default;
};

// A world-state value as the model sees it.
enum class StateValue : int8_t { kFalse = -1, kUnknown = 0, kTrue = 1 };

// A pair of state variables that are never true together.
struct StateConflict {
  std::string first;
  std::string second;
};

// The conflicts the dataset documents ("user is asleep" with "guests are
// present", and so on).
std::vector<StateConflict> DefaultStateConflicts();

// One (task, world state, label) example with its ground-truth explanation.
struct Datapoint {
  int task_index = 0;  // into the feedback list it was expanded from
  Task task;
  std::vector<StateValue> state;  // one per Vocabulary::state_variables
  Adaptation label = Adaptation::kDoNow;
  // The level's supporting explanations.
  std::vector<ConceptPair> explanations;
  // The state variable that triggered a conditional level, or -1.
  int trigger_state = -1;

  bool HasExplanation() const {
    return !explanations.empty() || trigger_state >= 0;
  }
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_TASK_TYPES_H_
