#ifndef TAACO_TOOLS_EVAL_LLM_FEWSHOT_BASELINE_H_
#define TAACO_TOOLS_EVAL_LLM_FEWSHOT_BASELINE_H_

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/prediction.h"
#include "common/llm/openai_client.h"

namespace taaco::eval {

// The LLM baseline: the prompt holds the user's whole training history
// (tasks, preference levels with their conditions, explanations) and the
// test situation (task and complete world state); the model answers with an
// adaptation and one reason, which is matched back to a task component and
// vocabulary concept, or to a state variable.
class LlmFewShotBaseline {
 public:
  LlmFewShotBaseline(OpenAiClient* client, const Vocabulary& vocabulary,
                     const std::vector<TaskFeedback>& training);

  struct Decision {
    Adaptation adaptation = Adaptation::kDoNow;
    std::optional<ExplanationItem> explanation;
    std::string raw_answer;
  };
  // Asks about one situation. An answer naming no adaptation is an error.
  absl::StatusOr<Decision> Decide(const Task& task,
                                  const std::vector<StateValue>& state);

  // The prompt for one situation (exposed for tests).
  std::string Prompt(const Task& task,
                     const std::vector<StateValue>& state) const;
  // Reads an answer (exposed for tests).
  absl::StatusOr<Decision> ParseAnswer(const std::string& answer,
                                       const Task& task) const;

 private:
  OpenAiClient* client_;
  const Vocabulary& vocabulary_;
  std::string history_;
};

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_LLM_FEWSHOT_BASELINE_H_
