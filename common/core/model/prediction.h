#ifndef TAACO_COMMON_CORE_MODEL_PREDICTION_H_
#define TAACO_COMMON_CORE_MODEL_PREDICTION_H_

#include <array>
#include <string>
#include <vector>

#include "absl/types/span.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/model_featurizer.h"

namespace taaco {

// One explanation of a prediction: the token the final layer's <OUT>
// attended to, with p = 1 - exp(-w).
struct ExplanationItem {
  bool is_state = false;
  ConceptPair pair;            // when !is_state (concept empty in the
                               // no-concepts ablation)
  std::string state_variable;  // when is_state
  double probability = 0;
  std::string sentence;
};

struct Prediction {
  Adaptation adaptation = Adaptation::kDoNow;
  std::array<double, kNumAdaptations> probabilities{};
  std::vector<ExplanationItem> explanations;  // best first
  // How much of the answer rests on estimated concept scores, in [0, 1]
  // (EstimatedShare); `probabilities` are already discounted by it.
  double estimated_share = 0;
};

// "electric drill is an object that can easily hurt someone without
// intending to".
std::string ExplanationSentence(const ConceptPair& pair);

// The conservative decision rule: the most probable adaptation, except that
// a DO_NOW or DO_LATER less probable than `floor` becomes REMIND (the robot
// asks instead of acting). A floor of 0 never changes the answer.
Adaptation ConservativeAdaptation(
    const std::array<double, kNumAdaptations>& probabilities, double floor);

// How much of a prediction rests on estimated concept scores: the share of
// the final layer's attention from <OUT> (over the task's tokens, <OUT>
// itself left out) that falls on concept tokens, each weighted by its
// score's uncertainty in [0, 1] (`pair_uncertainty`, parallel to the
// sample's concept tokens; 0 for rated scores). In [0, 1].
double EstimatedShare(const ModelSample& sample,
                      absl::Span<const float> out_attention,
                      absl::Span<const double> pair_uncertainty);

// An answer that rests on guesses must not be surer than they are: mixes the
// probabilities with the uniform distribution, p = (1 - share) p +
// share / 4, and records the share. The most probable adaptation stays the
// same; how sure it is falls, so that a confidence floor can catch it.
void DiscountEstimatedScores(double share, Prediction& prediction);

// The adaptation (softmax of `logits`) and the `num_explanations` tokens
// with the most final-layer attention from <OUT>, among the concept tokens
// and the true state facts of `sample`, which was featurized from `task`
// and `state`.
Prediction MakePrediction(const ModelSample& sample, const Task& task,
                          const std::vector<StateValue>& state,
                          const Vocabulary& vocabulary,
                          const std::array<float, kNumAdaptations>& logits,
                          absl::Span<const float> out_attention,
                          int num_explanations);

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_PREDICTION_H_
