#include "common/core/model/question_ranking.h"

#include <algorithm>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace taaco {
namespace {

absl::string_view Words(Adaptation adaptation) {
  switch (adaptation) {
    case Adaptation::kDoNow:
      return "do now";
    case Adaptation::kDoLater:
      return "do later";
    case Adaptation::kRemind:
      return "remind";
    case Adaptation::kNoAction:
      return "leave alone";
  }
  return "?";
}

RankedQuestion FromAnswer(const SituationAnswer& answer) {
  int first = 0;
  for (int c = 1; c < kNumAdaptations; ++c) {
    if (answer.probabilities[c] > answer.probabilities[first]) first = c;
  }
  int second = first == 0 ? 1 : 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    if (c != first && answer.probabilities[c] > answer.probabilities[second]) {
      second = c;
    }
  }
  RankedQuestion question;
  question.candidate = answer.candidate;
  question.true_variable = answer.true_variable;
  question.first = static_cast<Adaptation>(first);
  question.second = static_cast<Adaptation>(second);
  question.first_probability = answer.probabilities[first];
  question.second_probability = answer.probabilities[second];
  question.uncertainty =
      1.0 - (question.first_probability - question.second_probability);
  return question;
}

}  // namespace

absl::Status AnswerSituations(
    int candidate, int variables,
    absl::FunctionRef<absl::StatusOr<std::array<double, kNumAdaptations>>(
        const std::vector<StateValue>& state)>
        predict,
    std::vector<SituationAnswer>& answers) {
  std::vector<StateValue> state(variables);
  for (int true_variable = -1; true_variable < variables; ++true_variable) {
    std::fill(state.begin(), state.end(), StateValue::kFalse);
    if (true_variable >= 0) state[true_variable] = StateValue::kTrue;
    ASSIGN_OR_RETURN(const auto probabilities, predict(state));
    answers.push_back({candidate, true_variable, probabilities});
  }
  return absl::OkStatus();
}

std::vector<RankedQuestion> RankQuestions(
    absl::Span<const SituationAnswer> answers, int k) {
  // Each candidate's most uncertain situation; the first seen wins ties.
  std::vector<RankedQuestion> best;
  absl::flat_hash_map<int, size_t> slot;
  for (const SituationAnswer& answer : answers) {
    const RankedQuestion question = FromAnswer(answer);
    const auto [it, inserted] = slot.emplace(answer.candidate, best.size());
    if (inserted) {
      best.push_back(question);
    } else if (question.uncertainty > best[it->second].uncertainty) {
      best[it->second] = question;
    }
  }
  std::stable_sort(best.begin(), best.end(),
                   [](const RankedQuestion& a, const RankedQuestion& b) {
                     if (a.uncertainty != b.uncertainty) {
                       return a.uncertainty > b.uncertainty;
                     }
                     return a.candidate < b.candidate;
                   });
  if (k >= 0 && best.size() > static_cast<size_t>(k)) best.resize(k);
  return best;
}

std::string QuestionReason(const RankedQuestion& question,
                           const std::vector<std::string>& state_variables) {
  std::string reason = absl::StrCat("unsure between ", Words(question.first),
                                    " and ", Words(question.second));
  if (question.true_variable >= 0 &&
      question.true_variable < static_cast<int>(state_variables.size())) {
    absl::StrAppend(&reason, " when ", state_variables[question.true_variable]);
  } else {
    absl::StrAppend(&reason, " as usual");
  }
  return reason;
}

}  // namespace taaco
