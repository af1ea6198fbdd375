#ifndef TAACO_TOOLS_EVAL_RULE_BASED_BASELINE_H_
#define TAACO_TOOLS_EVAL_RULE_BASED_BASELINE_H_

#include <cstdint>
#include <random>
#include <vector>

#include "common/core/domain/task_types.h"

namespace taaco::eval {

// The end-user-programming baseline: every supporting explanation at a
// preference level becomes a rule "component present [and any of the
// level's conditions true] -> that adaptation"; each task's action text
// becomes a rule for its default level. Matching rules vote by count.
class RuleBasedBaseline {
 public:
  struct Rule {
    ComponentType type = ComponentType::kAction;
    std::string item;             // exact text
    std::string concept_text;     // empty for an action-text rule
    std::vector<int> conditions;  // state indices; empty = unconditional
    Adaptation adaptation = Adaptation::kDoNow;
  };
  struct Decision {
    Adaptation adaptation = Adaptation::kDoNow;
    bool matched = false;
    Rule explanation;  // a matching rule that voted for the decision
  };

  RuleBasedBaseline(const std::vector<TaskFeedback>& training,
                    const Vocabulary& vocabulary);

  // Ties are broken by a draw from `rng`; no matching rule gives do_now.
  Decision Decide(const Task& task, const std::vector<StateValue>& state,
                  std::mt19937_64& rng) const;

  const std::vector<Rule>& rules() const { return rules_; }

 private:
  std::vector<Rule> rules_;
};

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_RULE_BASED_BASELINE_H_
