#include "tools/eval/llm_fewshot_baseline.h"

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/text_normalization.h"

namespace taaco::eval {
namespace {

std::string DescribeTask(const Task& task) {
  return absl::StrCat("action \"", task.action, "\", activity \"",
                      task.activity, "\", objects [",
                      absl::StrJoin(task.objects, ", "), "], locations [",
                      absl::StrJoin(task.locations, ", "), "]");
}

std::string DescribePair(const ConceptPair& pair) {
  return absl::StrCat(ComponentTypeName(pair.type), " \"", pair.item, "\" ",
                      pair.concept_text);
}

constexpr const char* kAdaptationWords[] = {"do now", "do later", "remind",
                                            "no action"};

}  // namespace

LlmFewShotBaseline::LlmFewShotBaseline(
    OpenAiClient* client, const Vocabulary& vocabulary,
    const std::vector<TaskFeedback>& training)
    : client_(client), vocabulary_(vocabulary) {
  for (size_t i = 0; i < training.size(); ++i) {
    const TaskFeedback& feedback = training[i];
    absl::StrAppend(&history_, i + 1, ". ", DescribeTask(feedback.task), "\n");
    for (const PreferenceLevel& level : feedback.levels) {
      std::vector<std::string> reasons;
      for (const ConceptPair& pair : level.explanations)
        reasons.push_back(DescribePair(pair));
      std::vector<std::string> against;
      for (const ConceptPair& pair : level.opposing_explanations) {
        against.push_back(DescribePair(pair));
      }
      absl::StrAppend(
          &history_, "   - ",
          kAdaptationWords[static_cast<int>(level.adaptation)],
          level.conditions.empty()
              ? " (otherwise)"
              : absl::StrCat(" if any of: ",
                             absl::StrJoin(level.conditions, "; ")),
          reasons.empty()
              ? ""
              : absl::StrCat(" because ", absl::StrJoin(reasons, "; ")),
          against.empty()
              ? ""
              : absl::StrCat(" despite ", absl::StrJoin(against, "; ")),
          "\n");
    }
  }
}

std::string LlmFewShotBaseline::Prompt(
    const Task& task, const std::vector<StateValue>& state) const {
  std::vector<std::string> facts;
  for (size_t s = 0; s < state.size() && s < vocabulary_.state_variables.size();
       ++s) {
    if (state[s] == StateValue::kUnknown) continue;
    facts.push_back(
        absl::StrCat(vocabulary_.state_variables[s], ": ",
                     state[s] == StateValue::kTrue ? "true" : "false"));
  }
  return absl::StrCat(
      "A household robot assists a person. For each task it can do it now, do "
      "it later, "
      "remind the person, or take no action. This person gave the following "
      "preferences "
      "for past tasks (levels are read in order; a level with conditions "
      "applies when any "
      "condition holds; 'otherwise' is the default):\n",
      history_, "\nNew situation. Task: ", DescribeTask(task),
      "\nWorld state: ", absl::StrJoin(facts, "; "),
      "\n\nWhat would this person want? Answer with exactly two lines:\n"
      "adaptation: <do now | do later | remind | no action>\n"
      "reason: <component type> \"<component>\" <concept>   or   reason: state "
      "<state "
      "variable>\n");
}

absl::StatusOr<LlmFewShotBaseline::Decision> LlmFewShotBaseline::ParseAnswer(
    const std::string& answer, const Task& task) const {
  Decision decision;
  decision.raw_answer = answer;
  const std::string lower = absl::AsciiStrToLower(answer);
  // The adaptation: the first of the four phrases after "adaptation:", or
  // anywhere if the model ignored the format.
  size_t from = lower.find("adaptation");
  if (from == std::string::npos) from = 0;
  size_t best_position = std::string::npos;
  for (int a = 0; a < kNumAdaptations; ++a) {
    const size_t position = lower.find(kAdaptationWords[a], from);
    if (position < best_position) {
      best_position = position;
      decision.adaptation = static_cast<Adaptation>(a);
    }
  }
  if (best_position == std::string::npos) {
    return absl::DataLossError(
        absl::StrCat("no adaptation in: ", answer.substr(0, 200)));
  }
  // The reason: a state variable, or the longest concept of the vocabulary
  // mentioned, attached to a component of the task mentioned with it.
  const size_t reason_at = lower.find("reason");
  const std::string reason = NormalizeText(
      reason_at == std::string::npos ? lower : lower.substr(reason_at));
  for (const std::string& variable : vocabulary_.state_variables) {
    if (absl::StrContains(reason, NormalizeText(variable)) &&
        absl::StrContains(reason, "state")) {
      ExplanationItem item;
      item.is_state = true;
      item.state_variable = variable;
      item.sentence = variable;
      decision.explanation = item;
      return decision;
    }
  }
  size_t longest = 0;
  for (ComponentType type : kAllComponentTypes) {
    for (const std::string& concept_text : vocabulary_.ConceptsOf(type)) {
      if (!absl::StrContains(reason, NormalizeText(concept_text))) continue;
      for (const std::string& item : task.Items(type)) {
        if (absl::StrContains(reason, NormalizeText(item)) &&
            concept_text.size() > longest) {
          longest = concept_text.size();
          ExplanationItem explanation;
          explanation.pair = {type, item, concept_text};
          explanation.sentence = ExplanationSentence(explanation.pair);
          decision.explanation = explanation;
        }
      }
    }
  }
  return decision;
}

absl::StatusOr<LlmFewShotBaseline::Decision> LlmFewShotBaseline::Decide(
    const Task& task, const std::vector<StateValue>& state) {
  absl::StatusOr<std::string> answer =
      client_->Complete(Prompt(task, state), 120);
  if (!answer.ok()) return answer.status();
  return ParseAnswer(*answer, task);
}

}  // namespace taaco::eval
