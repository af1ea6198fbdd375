#ifndef TAACO_TOOLS_EVAL_EVALUATION_RUNNER_H_
#define TAACO_TOOLS_EVAL_EVALUATION_RUNNER_H_

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/model/model_config.h"
#include "tools/eval/evaluation_metrics.h"

namespace taaco::eval {

// The rows of the evaluation table.
inline const std::vector<std::string>& AllConditions() {
  static const std::vector<std::string> kAll = {"taaco",
                                                "oracle",
                                                "no_concepts",
                                                "no_concept_training",
                                                "rule_based",
                                                "llm_fewshot",
                                                "taaco_plus",
                                                "taaco_prior",
                                                "taaco_incremental",
                                                "taaco_active",
                                                "unseen_components"};
  return kAll;
}

// Our improvements, each switchable on its own.
struct PlusOptions {
  // Pairs named in training explanations take the user's verdict (score 1),
  // and similar components of the same type are pulled toward it.
  bool calibration = true;
  // Cosine similarity (hashed n-gram embedding) above which a component
  // inherits a named pair's correction, in proportion to the similarity.
  double calibration_similarity = 0.5;
};

struct EvalOptions {
  std::string data_dir;
  std::vector<std::string> personas = {"personaA", "personaB", "personaC",
                                       "personaD"};
  std::vector<int> train_sizes = {10, 20, 30, 40};
  // Fold k tests the tasks whose index is k modulo `split` (the paper's
  // authors split into 3: tasks[k::3]); the first `folds` of them run.
  int split = 5;
  int folds = 5;
  int seeds = 3;
  std::vector<std::string> conditions = {"taaco", "oracle", "no_concepts",
                                         "no_concept_training", "rule_based"};
  ModelConfig model_config = ModelConfig::Default();
  // Models per prediction in every trained condition, each trained from its
  // own seed, their probabilities averaged (1 = one model).
  int ensemble = 1;
  PlusOptions plus;
  // taaco_prior: the personas whose feedback trains the population prior
  // (the evaluated persona's own is always left out); empty: every loaded
  // persona.
  std::vector<std::string> prior_personas;
  // taaco_incremental: epochs of each warm retrain after a new task.
  int incremental_epochs = 15;
  // taaco_incremental: the promotion rule's tolerance (personalization's
  // --promotion_tolerance).
  double promotion_tolerance = 0.02;
  // taaco_active: how the next task is chosen from the fold's training
  // pool, with the answers so far only: "margin" (SuggestQuestions' rule:
  // the task whose most uncertain situation has the smallest gap between
  // the two most probable adaptations), "entropy" (the largest entropy of
  // the four over its situations), "coverage" (the most action, activity,
  // object and location texts not yet among the answered tasks) or "first"
  // (pool order, as taaco_prior, but learned one task at a time like the
  // others).
  std::string active_strategy = "margin";
  // taaco_active, for choosing the strategy without the test folds: every
  // fourth task of the training pool is held out and tested on instead of
  // the fold's test tasks (and never chosen).
  bool active_inner_validation = false;
  // taaco_active: the model measured at N is trained in full from the
  // prior on the N tasks asked, as personalization settles a user's warm
  // retrains once they are quiet (--settle_after); false measures the
  // last warm retrain's model. The tasks are picked with the warm models
  // either way (answers given in a row).
  bool active_settle = true;
  // taaco_active: each answer is settled before the next question, so that
  // every pick uses a model trained in full on the answers so far (answers
  // spaced further apart than --settle_after).
  bool active_spaced = false;
  int threads = 2;
  // Analysis only: test on the feedback's partial states (unknowns stay
  // unknown) instead of complete robot states, to measure what the
  // irrelevant facts cost.
  bool partial_test_states = false;
  // unseen_components: how the unseen components' scores are estimated
  // (concept-scoring's estimator by default), and whether the answers are
  // discounted for resting on estimates.
  ScoreEstimatorOptions unseen_estimator;
  bool unseen_discount = true;
  // llm_fewshot's endpoint (OpenAI-compatible); empty: it is skipped.
  std::string llm_base_url;
  std::string llm_model = "gpt-4o-mini";
  std::string llm_api_key;  // never logged
  double llm_timeout_seconds = 60;
};

// One trained-and-tested combination.
struct RunRecord {
  std::string persona;
  int fold = 0;
  int seed = 0;
  int train_size = 0;
  std::string condition;
  int train_tasks = 0;
  int train_datapoints = 0;
  double train_seconds = 0;
  double train_accuracy = -1;
  // taaco_incremental, taaco_active: each warm retrain's seconds, in
  // arrival order.
  std::vector<double> retrain_seconds;
  // taaco_active: the training pool's indices in the order they were
  // chosen.
  std::vector<int> chosen_tasks;
  // taaco_incremental: what personalization's PromotionCheck would have
  // done with each retrain (against the last version it promoted), and how
  // the test folds judge that. The retrains themselves are not changed.
  struct Promotions {
    int checks = 0;  // retrains with a serving version to compare with
    // Rejected at first, and still after the second training from
    // scratch (another seed) that personalization then makes.
    int rejected_first = 0;
    int rejected = 0;
    // Rejected though better on the test points than the serving version
    // (a good model held back), and promoted though worse there.
    int rejected_better = 0;
    int promoted_worse = 0;
    // Test accuracy of the last retrain, and of what the rule would serve
    // at the end.
    double final_accuracy = -1;
    double gated_accuracy = -1;
    // Test points where they act and the person said no action.
    int final_prohibited = 0;
    int gated_prohibited = 0;
  } promotions;
  Metrics metrics;
  std::vector<Outcome> outcomes;
  // Per test datapoint (model conditions): class probabilities, for the
  // conservative decision-rule trade-off.
  std::vector<std::array<double, 4>> probabilities;
  // unseen_components: the share of the test points' concept scores that
  // were estimated, and the mean of their answers' estimated_share.
  double estimated_pairs = -1;
  double estimated_share = -1;
};

struct EvalResult {
  std::vector<RunRecord> runs;
  // Conditions not run, with the reason.
  std::vector<std::pair<std::string, std::string>> skipped;
  double wall_seconds = 0;
};

// Runs the protocol: per persona, folds by task index mod `split`, the first N
// training tasks, every condition and seed; `progress(done, total)` is
// called as jobs finish (from worker threads, serialized).
absl::StatusOr<EvalResult> RunEvaluation(
    const EvalOptions& options,
    const std::function<void(int, int)>& progress = nullptr);

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_EVALUATION_RUNNER_H_
