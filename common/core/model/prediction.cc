#include "common/core/model/prediction.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/core/nn/taaco_network.h"

namespace taaco {
namespace {

absl::string_view Article(ComponentType type) {
  return type == ComponentType::kAction || type == ComponentType::kActivity ||
                 type == ComponentType::kObject
             ? "an"
             : "a";
}

}  // namespace

std::string ExplanationSentence(const ConceptPair& pair) {
  const absl::string_view type_name = ComponentTypeName(pair.type);
  if (pair.concept_text.empty()) {
    return absl::StrCat(pair.item, " (", type_name, ")");
  }
  // Concepts are relative clauses ("can easily hurt ...") or already start
  // with "that" ("that a user might want ...").
  const bool has_that = absl::StartsWith(pair.concept_text, "that ");
  return absl::StrCat(pair.item, " is ", Article(pair.type), " ", type_name,
                      has_that ? " " : " that ", pair.concept_text);
}

Adaptation ConservativeAdaptation(
    const std::array<double, kNumAdaptations>& probabilities, double floor) {
  int best = 0;
  for (int c = 1; c < kNumAdaptations; ++c) {
    if (probabilities[c] > probabilities[best]) best = c;
  }
  const Adaptation adaptation = static_cast<Adaptation>(best);
  if ((adaptation == Adaptation::kDoNow ||
       adaptation == Adaptation::kDoLater) &&
      probabilities[best] < floor) {
    return Adaptation::kRemind;
  }
  return adaptation;
}

double EstimatedShare(const ModelSample& sample,
                      absl::Span<const float> out_attention,
                      absl::Span<const double> pair_uncertainty) {
  double total = 0, estimated = 0;
  size_t pair = 0;
  const size_t n = std::min(sample.tokens.size(), out_attention.size());
  for (size_t t = 1; t < n; ++t) {
    const double attention = std::max(0.0, double{out_attention[t]});
    total += attention;
    if (sample.tokens[t].kind != nn::TokenKind::kConcept) continue;
    if (pair < pair_uncertainty.size()) {
      estimated += attention * std::clamp(pair_uncertainty[pair], 0.0, 1.0);
    }
    ++pair;
  }
  return total > 0 ? std::clamp(estimated / total, 0.0, 1.0) : 0.0;
}

void DiscountEstimatedScores(double share, Prediction& prediction) {
  share = std::clamp(share, 0.0, 1.0);
  for (double& p : prediction.probabilities) {
    p = (1 - share) * p + share / kNumAdaptations;
  }
  prediction.estimated_share = share;
}

Prediction MakePrediction(const ModelSample& sample, const Task& task,
                          const std::vector<StateValue>& state,
                          const Vocabulary& vocabulary,
                          const std::array<float, kNumAdaptations>& logits,
                          absl::Span<const float> attention,
                          int num_explanations) {
  Prediction prediction;
  const float max_logit = *std::max_element(logits.begin(), logits.end());
  double sum = 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    prediction.probabilities[c] = std::exp(double(logits[c] - max_logit));
    sum += prediction.probabilities[c];
  }
  int best = 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    prediction.probabilities[c] /= sum;
    if (prediction.probabilities[c] > prediction.probabilities[best]) best = c;
  }
  prediction.adaptation = static_cast<Adaptation>(best);

  // A fact that does not hold explains nothing ("because the user is
  // asleep" while they are awake), so only true state facts compete.
  std::vector<int> candidates;
  candidates.reserve(sample.tokens.size());
  for (int t = 1; t < static_cast<int>(sample.tokens.size()); ++t) {
    const TokenOrigin& origin = sample.origins[t];
    if (origin.kind == nn::TokenKind::kState &&
        state[origin.state_index] != StateValue::kTrue) {
      continue;
    }
    candidates.push_back(t);
  }
  const int k =
      std::clamp(num_explanations, 0, static_cast<int>(candidates.size()));
  std::partial_sort(candidates.begin(), candidates.begin() + k,
                    candidates.end(), [&](int a, int b) {
                      return attention[a] > attention[b] ||
                             (attention[a] == attention[b] && a < b);
                    });
  for (int i = 0; i < k; ++i) {
    const TokenOrigin& origin = sample.origins[candidates[i]];
    ExplanationItem item;
    item.probability =
        nn::ExplanationProbability(double(attention[candidates[i]]));
    if (origin.kind == nn::TokenKind::kState) {
      item.is_state = true;
      item.state_variable = vocabulary.state_variables[origin.state_index];
      item.sentence = item.state_variable;
    } else {
      item.pair.type = origin.type;
      item.pair.item = task.Items(origin.type)[origin.item_index];
      if (origin.concept_index >= 0) {
        item.pair.concept_text =
            vocabulary.ConceptsOf(origin.type)[origin.concept_index];
      }
      item.sentence = ExplanationSentence(item.pair);
    }
    prediction.explanations.push_back(std::move(item));
  }
  return prediction;
}

}  // namespace taaco
