#ifndef TAACO_COMMON_CORE_MODEL_QUESTION_RANKING_H_
#define TAACO_COMMON_CORE_MODEL_QUESTION_RANKING_H_

#include <array>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "common/core/domain/task_types.h"

namespace taaco {

// What a model answered for one candidate task in one situation: every
// state variable false, or exactly `true_variable` true.
struct SituationAnswer {
  int candidate = 0;
  int true_variable = -1;  // -1: all false ("as usual")
  std::array<double, kNumAdaptations> probabilities{};
};

// Answers `candidate` with `predict` in every situation a question may be
// about, over `variables` state variables: all false ("as usual"), then
// each true alone; appended to `answers` in that order.
absl::Status AnswerSituations(
    int candidate, int variables,
    absl::FunctionRef<absl::StatusOr<std::array<double, kNumAdaptations>>(
        const std::vector<StateValue>& state)>
        predict,
    std::vector<SituationAnswer>& answers);

// A question worth asking: the model's most uncertain situation of one
// candidate.
struct RankedQuestion {
  int candidate = 0;
  int true_variable = -1;
  // Its two most probable adaptations there, most probable first.
  Adaptation first = Adaptation::kDoNow;
  Adaptation second = Adaptation::kDoLater;
  double first_probability = 0;
  double second_probability = 0;
  // 1 - (first - second probability): 1 is a coin toss.
  double uncertainty = 0;
};

// Uncertainty sampling by margin: for each candidate its situation with the
// smallest gap between the two most probable adaptations, then the
// candidates by that gap, smallest first; at most `k`. Ties go to the
// earlier candidate and, within one, to the earlier situation (as usual
// first), so the order is deterministic.
std::vector<RankedQuestion> RankQuestions(
    absl::Span<const SituationAnswer> answers, int k);

// "unsure between do now and remind when guests are present" (or "as
// usual" when no variable is true).
std::string QuestionReason(const RankedQuestion& question,
                           const std::vector<std::string>& state_variables);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_QUESTION_RANKING_H_
