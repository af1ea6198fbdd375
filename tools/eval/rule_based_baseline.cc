#include "tools/eval/rule_based_baseline.h"

#include <algorithm>
#include <array>

namespace taaco::eval {

RuleBasedBaseline::RuleBasedBaseline(const std::vector<TaskFeedback>& training,
                                     const Vocabulary& vocabulary) {
  for (const TaskFeedback& feedback : training) {
    for (const PreferenceLevel& level : feedback.levels) {
      std::vector<int> conditions;
      for (const std::string& condition : level.conditions) {
        const int index = vocabulary.StateIndex(condition);
        if (index >= 0) conditions.push_back(index);
      }
      for (const ConceptPair& pair : level.explanations) {
        rules_.push_back({pair.type, pair.item, pair.concept_text, conditions,
                          level.adaptation});
      }
    }
    for (const PreferenceLevel& level : feedback.levels) {
      if (!level.conditions.empty()) continue;
      rules_.push_back({ComponentType::kAction,
                        feedback.task.action,
                        "",
                        {},
                        level.adaptation});
      break;
    }
  }
}

RuleBasedBaseline::Decision RuleBasedBaseline::Decide(
    const Task& task, const std::vector<StateValue>& state,
    std::mt19937_64& rng) const {
  std::array<int, kNumAdaptations> votes{};
  std::array<const Rule*, kNumAdaptations> first_rule{};
  for (const Rule& rule : rules_) {
    const absl::Span<const std::string> items = task.Items(rule.type);
    if (std::find(items.begin(), items.end(), rule.item) == items.end()) {
      continue;
    }
    if (!rule.conditions.empty()) {
      const bool any_true = std::any_of(
          rule.conditions.begin(), rule.conditions.end(),
          [&](int index) { return state[index] == StateValue::kTrue; });
      if (!any_true) continue;
    }
    const int a = static_cast<int>(rule.adaptation);
    ++votes[a];
    if (first_rule[a] == nullptr) first_rule[a] = &rule;
  }
  Decision decision;
  const int best_votes = *std::max_element(votes.begin(), votes.end());
  if (best_votes == 0) return decision;
  std::vector<int> tied;
  for (int a = 0; a < kNumAdaptations; ++a) {
    if (votes[a] == best_votes) tied.push_back(a);
  }
  std::uniform_int_distribution<size_t> pick(0, tied.size() - 1);
  const int chosen = tied[tied.size() == 1 ? 0 : pick(rng)];
  decision.adaptation = static_cast<Adaptation>(chosen);
  decision.matched = true;
  decision.explanation = *first_rule[chosen];
  return decision;
}

}  // namespace taaco::eval
