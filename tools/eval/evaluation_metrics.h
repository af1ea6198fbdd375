#ifndef TAACO_TOOLS_EVAL_EVALUATION_METRICS_H_
#define TAACO_TOOLS_EVAL_EVALUATION_METRICS_H_

#include <array>
#include <vector>

#include "common/core/domain/task_types.h"

namespace taaco::eval {

// The paper's four exclusive error kinds.
enum class ErrorKind {
  kNone,
  kPerformedProhibitedTask,  // did it (now/later) though the person said
                             // remind or no action
  kSkippedTask,              // predicted no action, otherwise wrong
  kDelayOrDisturbance,       // do now <-> do later
  kUnnecessaryInteraction,   // predicted remind wrongly
};

ErrorKind ClassifyError(Adaptation truth, Adaptation predicted);

// One test datapoint's outcome.
struct Outcome {
  Adaptation truth = Adaptation::kDoNow;
  Adaptation predicted = Adaptation::kDoNow;
  bool has_explanation = false;      // the datapoint has a ground-truth set
  bool explanation_correct = false;  // top explanation in that set
};

struct Metrics {
  int datapoints = 0;
  double accuracy = 0;
  // Over datapoints with a ground-truth set and a correct prediction; -1
  // when there are none.
  double explanation_accuracy = -1;
  int explanation_count = 0;
  // The authors' headline count: over every datapoint with a ground-truth
  // set, whatever was predicted; -1 when there are none.
  double explanation_accuracy_all = -1;
  int explanation_count_all = 0;
  double macro_f1 = 0;
  // Fractions of all datapoints.
  double performed_prohibited_task = 0;
  double skipped_task = 0;
  double delay_or_disturbance = 0;
  double unnecessary_interaction = 0;
};

Metrics ComputeMetrics(const std::vector<Outcome>& outcomes);

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_EVALUATION_METRICS_H_
