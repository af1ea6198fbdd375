#include "tools/eval/evaluation_metrics.h"

namespace taaco::eval {

ErrorKind ClassifyError(Adaptation truth, Adaptation predicted) {
  if (truth == predicted) return ErrorKind::kNone;
  const bool performs =
      predicted == Adaptation::kDoNow || predicted == Adaptation::kDoLater;
  const bool prohibited =
      truth == Adaptation::kRemind || truth == Adaptation::kNoAction;
  if (performs && prohibited) return ErrorKind::kPerformedProhibitedTask;
  if (predicted == Adaptation::kNoAction) return ErrorKind::kSkippedTask;
  if (performs) return ErrorKind::kDelayOrDisturbance;
  return ErrorKind::kUnnecessaryInteraction;
}

Metrics ComputeMetrics(const std::vector<Outcome>& outcomes) {
  Metrics metrics;
  metrics.datapoints = static_cast<int>(outcomes.size());
  if (outcomes.empty()) return metrics;
  int correct = 0, explained = 0, explained_correct = 0,
      explained_correct_all = 0;
  std::array<int, kNumAdaptations> true_positive{}, predicted_count{},
      truth_count{};
  std::array<int, 5> errors{};
  for (const Outcome& outcome : outcomes) {
    const int t = static_cast<int>(outcome.truth);
    const int p = static_cast<int>(outcome.predicted);
    ++truth_count[t];
    ++predicted_count[p];
    if (outcome.has_explanation) {
      ++metrics.explanation_count_all;
      if (outcome.explanation_correct) ++explained_correct_all;
    }
    if (t == p) {
      ++correct;
      ++true_positive[t];
      if (outcome.has_explanation) {
        ++explained;
        if (outcome.explanation_correct) ++explained_correct;
      }
    }
    ++errors[static_cast<int>(ClassifyError(outcome.truth, outcome.predicted))];
  }
  const double n = outcomes.size();
  metrics.accuracy = correct / n;
  metrics.explanation_count = explained;
  if (explained > 0)
    metrics.explanation_accuracy = double(explained_correct) / explained;
  if (metrics.explanation_count_all > 0) {
    metrics.explanation_accuracy_all =
        double(explained_correct_all) / metrics.explanation_count_all;
  }
  // Macro-F1 over the classes present in truth or prediction.
  double f1_sum = 0;
  int classes = 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    if (truth_count[c] == 0 && predicted_count[c] == 0) continue;
    ++classes;
    const double denominator = truth_count[c] + predicted_count[c];
    f1_sum += denominator > 0 ? 2.0 * true_positive[c] / denominator : 0;
  }
  metrics.macro_f1 = classes > 0 ? f1_sum / classes : 0;
  metrics.performed_prohibited_task =
      errors[static_cast<int>(ErrorKind::kPerformedProhibitedTask)] / n;
  metrics.skipped_task = errors[static_cast<int>(ErrorKind::kSkippedTask)] / n;
  metrics.delay_or_disturbance =
      errors[static_cast<int>(ErrorKind::kDelayOrDisturbance)] / n;
  metrics.unnecessary_interaction =
      errors[static_cast<int>(ErrorKind::kUnnecessaryInteraction)] / n;
  return metrics;
}

}  // namespace taaco::eval
