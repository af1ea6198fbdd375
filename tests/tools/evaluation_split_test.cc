// taaco-eval's folds by task index modulo --split (3 is the paper's
// authors' tasks[k::3]): every fold runs, each tests some tasks, and over
// the folds every task is tested exactly once, whatever the split.
#include <map>
#include <set>

#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tools/eval/evaluation_runner.h"

namespace taaco::eval {
namespace {

// The rule-based baseline: no training, so the split alone is measured.
EvalOptions RuleBased(int split) {
  EvalOptions options;
  options.data_dir = ResolveDataDir("");
  options.personas = {"personaA"};
  options.prior_personas = {"personaB"};
  options.train_sizes = {10};
  options.split = split;
  options.folds = split;
  options.seeds = 1;
  options.conditions = {"rule_based"};
  options.threads = 1;
  return options;
}

TEST(EvaluationSplitTest, EveryTaskIsTestedOnceWhateverTheSplit) {
  std::map<int, int> tested;  // split -> test datapoints over its folds
  for (int split : {3, 5}) {
    const absl::StatusOr<EvalResult> result = RunEvaluation(RuleBased(split));
    ASSERT_TRUE(result.ok()) << result.status();
    ASSERT_EQ(result->runs.size(), static_cast<size_t>(split));
    std::set<int> folds;
    for (const RunRecord& run : result->runs) {
      folds.insert(run.fold);
      EXPECT_GT(run.metrics.datapoints, 0) << "split " << split;
      EXPECT_EQ(run.train_tasks, 10);
      tested[split] += run.metrics.datapoints;
    }
    EXPECT_EQ(folds.size(), static_cast<size_t>(split));
    EXPECT_EQ(*folds.rbegin(), split - 1);
  }
  // A task's test states do not depend on its fold: the same total.
  EXPECT_EQ(tested[3], tested[5]);
}

}  // namespace
}  // namespace taaco::eval
