#include "common/core/domain/datapoint_expansion.h"

#include "absl/strings/str_cat.h"

namespace taaco {
namespace {

// Index pairs of the conflicts whose variables both exist in the vocabulary.
std::vector<std::pair<int, int>> ConflictIndices(
    const Vocabulary& vocabulary, const std::vector<StateConflict>& conflicts) {
  std::vector<std::pair<int, int>> out;
  for (const StateConflict& conflict : conflicts) {
    const int a = vocabulary.StateIndex(conflict.first);
    const int b = vocabulary.StateIndex(conflict.second);
    if (a >= 0 && b >= 0) out.emplace_back(a, b);
  }
  return out;
}

bool Consistent(const std::vector<StateValue>& state,
                const std::vector<std::pair<int, int>>& conflicts) {
  for (auto [a, b] : conflicts) {
    if (state[a] == StateValue::kTrue && state[b] == StateValue::kTrue) {
      return false;
    }
  }
  return true;
}

}  // namespace

absl::StatusOr<std::vector<Datapoint>> ExpandForTraining(
    const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary) {
  std::vector<Datapoint> out;
  const size_t num_states = vocabulary.state_variables.size();
  for (size_t t = 0; t < feedback.size(); ++t) {
    const TaskFeedback& task_feedback = feedback[t];
    std::vector<int> earlier_conditions;  // conditions of levels seen so far
    std::vector<int> all_conditions;
    for (const PreferenceLevel& level : task_feedback.levels) {
      for (const std::string& condition : level.conditions) {
        const int index = vocabulary.StateIndex(condition);
        if (index < 0) {
          return absl::InvalidArgumentError(absl::StrCat(
              "task ", t, " (\"", task_feedback.task.action,
              "\"): condition \"", condition, "\" is not a state variable"));
        }
        all_conditions.push_back(index);
      }
    }
    bool default_seen = false;
    for (const PreferenceLevel& level : task_feedback.levels) {
      Datapoint base;
      base.task_index = static_cast<int>(t);
      base.task = task_feedback.task;
      base.label = level.adaptation;
      base.explanations = level.explanations;
      base.state.assign(num_states, StateValue::kUnknown);
      if (level.conditions.empty()) {
        // Only the first default level can ever apply.
        if (default_seen) continue;
        default_seen = true;
        for (int index : all_conditions) base.state[index] = StateValue::kFalse;
        out.push_back(std::move(base));
        continue;
      }
      for (int index : earlier_conditions) {
        base.state[index] = StateValue::kFalse;
      }
      std::vector<int> level_conditions;
      for (const std::string& condition : level.conditions) {
        level_conditions.push_back(vocabulary.StateIndex(condition));
      }
      for (int index : level_conditions) {
        Datapoint point = base;
        point.state[index] = StateValue::kTrue;
        point.trigger_state = index;
        out.push_back(std::move(point));
      }
      earlier_conditions.insert(earlier_conditions.end(),
                                level_conditions.begin(),
                                level_conditions.end());
    }
  }
  return out;
}

void CompleteStateUniformly(std::vector<StateValue>& state,
                            const Vocabulary& vocabulary,
                            const std::vector<StateConflict>& conflicts,
                            std::mt19937_64& rng) {
  const auto conflict_indices = ConflictIndices(vocabulary, conflicts);
  std::vector<int> unknown;
  for (size_t i = 0; i < state.size(); ++i) {
    if (state[i] == StateValue::kUnknown)
      unknown.push_back(static_cast<int>(i));
  }
  if (unknown.empty()) return;
  // At most a few dozen variables in practice; enumerate when small, else
  // rejection-sample (uniform over valid assignments either way).
  std::vector<uint64_t> valid;
  if (unknown.size() <= 16) {
    std::vector<StateValue> trial = state;
    for (uint64_t mask = 0; mask < (uint64_t{1} << unknown.size()); ++mask) {
      for (size_t j = 0; j < unknown.size(); ++j) {
        trial[unknown[j]] =
            (mask >> j) & 1 ? StateValue::kTrue : StateValue::kFalse;
      }
      if (Consistent(trial, conflict_indices)) valid.push_back(mask);
    }
    uint64_t chosen = 0;
    if (!valid.empty()) {
      std::uniform_int_distribution<size_t> pick(0, valid.size() - 1);
      chosen = valid[pick(rng)];
    }
    for (size_t j = 0; j < unknown.size(); ++j) {
      state[unknown[j]] =
          (chosen >> j) & 1 ? StateValue::kTrue : StateValue::kFalse;
    }
    return;
  }
  std::vector<StateValue> trial = state;
  for (int attempt = 0; attempt < 10000; ++attempt) {
    for (int index : unknown) {
      trial[index] = (rng() & 1) ? StateValue::kTrue : StateValue::kFalse;
    }
    if (Consistent(trial, conflict_indices)) {
      state = trial;
      return;
    }
  }
  for (int index : unknown) state[index] = StateValue::kFalse;
}

absl::StatusOr<std::vector<Datapoint>> ExpandForTesting(
    const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary,
    const std::vector<StateConflict>& conflicts, uint64_t seed) {
  absl::StatusOr<std::vector<Datapoint>> points =
      ExpandForTraining(feedback, vocabulary);
  if (!points.ok()) return points.status();
  std::mt19937_64 rng(seed);
  for (Datapoint& point : *points) {
    CompleteStateUniformly(point.state, vocabulary, conflicts, rng);
  }
  return points;
}

Adaptation ResolveAdaptation(const TaskFeedback& feedback,
                             const Vocabulary& vocabulary,
                             const std::vector<StateValue>& state) {
  for (const PreferenceLevel& level : feedback.levels) {
    if (level.conditions.empty()) return level.adaptation;
    for (const std::string& condition : level.conditions) {
      const int index = vocabulary.StateIndex(condition);
      if (index >= 0 && state[index] == StateValue::kTrue) {
        return level.adaptation;
      }
    }
  }
  return feedback.levels.empty() ? Adaptation::kDoNow
                                 : feedback.levels.back().adaptation;
}

}  // namespace taaco
