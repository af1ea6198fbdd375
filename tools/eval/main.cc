// taaco-eval: the paper's evaluation protocol on the public dataset, with
// baselines, ablations and our improvements.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/core/domain/score_estimator.h"
#include "common/util/allocator_tuning.h"
#include "common/util/data_dir.h"
#include "tools/eval/evaluation_report.h"
#include "tools/eval/evaluation_runner.h"

ABSL_FLAG(
    std::string, data_dir, "",
    "The TAACo dataset (default: $TAACO_DATA_DIR or ../shared/taaco-data)");
ABSL_FLAG(std::string, personas, "personaA,personaB,personaC,personaD",
          "Comma-separated personas");
ABSL_FLAG(std::string, train_sizes, "10,20,30,40", "Feedback budgets N");
ABSL_FLAG(int, folds, 5,
          "Folds the tasks are split into, by index modulo this, all of them "
          "run (--folds=3 is the paper's authors' split, tasks[k::3]); with "
          "--split, how many of its folds run");
ABSL_FLAG(int, split, 0,
          "Folds the tasks are split into when only the first --folds of "
          "them run (--split=5 --folds=1: fold 0 of 5); 0: --folds; 2-10");
ABSL_FLAG(int, seeds, 3, "Training seeds per fold");
ABSL_FLAG(std::string, conditions,
          "taaco,oracle,no_concepts,no_concept_training,rule_based,llm_fewshot,"
          "taaco_plus",
          "Comma-separated conditions (also taaco_prior, taaco_incremental, "
          "unseen_components)");
ABSL_FLAG(bool, paper_config, false,
          "Train with the paper's configuration instead of our default");
ABSL_FLAG(bool, quick, false,
          "CI mode: personaA and personaB, one fold, N=40, one seed, "
          "taaco/oracle/rule_based");
ABSL_FLAG(std::string, json_out, "", "Write every number here as JSON");
ABSL_FLAG(std::string, plots_dir, "", "Write PNG plots here (gnuplot)");
ABSL_FLAG(int, threads, 2, "Worker threads");
ABSL_FLAG(std::string, prior_personas, "",
          "taaco_prior: comma-separated personas whose feedback trains the "
          "population prior (the evaluated persona's own never does); empty: "
          "every loaded persona");
ABSL_FLAG(double, promotion_tolerance, 0.02,
          "taaco_incremental: the promotion rule's accuracy tolerance, as "
          "personalization's --promotion_tolerance");
ABSL_FLAG(int, incremental_epochs, 15,
          "taaco_incremental: epochs of each warm retrain after a new task");
ABSL_FLAG(std::string, active_strategy, "margin",
          "taaco_active: how the next task is chosen from the training pool: "
          "margin (SuggestQuestions' rule), entropy, coverage (the most "
          "components not yet answered) or first (pool order)");
ABSL_FLAG(bool, active_inner_validation, false,
          "taaco_active: test on every fourth task of the training pool "
          "(held out of it) instead of the test fold, to choose a strategy "
          "without the test folds");
ABSL_FLAG(bool, active_settle, true,
          "taaco_active: measure, at each N, the model trained in full from "
          "the prior on the tasks asked, as personalization settles warm "
          "retrains (--settle_after); false measures the last warm retrain");
ABSL_FLAG(bool, active_spaced, false,
          "taaco_active: each answer is settled before the next question "
          "(answers further apart than personalization's --settle_after), "
          "so every pick uses a model trained in full on the answers so far");
ABSL_FLAG(bool, partial_test_states, false,
          "Analysis: test on the feedback's partial states instead of complete "
          "robot states (measures what irrelevant facts cost)");
ABSL_FLAG(
    std::string, config_overrides, "",
    "Model configuration overrides as key=value pairs separated by spaces, "
    "e.g. \"dropout=0.1 cosine_decay=1\" (applied last)");
ABSL_FLAG(double, state_augmentation, -1,
          "Override the model's state augmentation probability (-1: keep)");
ABSL_FLAG(int, max_epochs, -1, "Override the model's epochs (-1: keep)");
ABSL_FLAG(int, ff_width, -1, "Override the feed-forward width (-1: keep)");
ABSL_FLAG(double, learning_rate, -1, "Override the learning rate (-1: keep)");
ABSL_FLAG(int, batch_size, -1, "Override the batch size (-1: keep)");
ABSL_FLAG(
    bool, plus_calibration, true,
    "taaco_plus: per-user commonsense calibration from training feedback");
ABSL_FLAG(double, plus_calibration_similarity, 0.5,
          "taaco_plus: similarity threshold of calibration's propagation");
ABSL_FLAG(int, ensemble, 1,
          "Models averaged per prediction in every trained condition, each "
          "from its own seed");
ABSL_FLAG(std::string, unseen_estimator, "regression",
          "unseen_components: how unseen components' scores are estimated: "
          "regression (concept-scoring's), neighbour_mean (the simpler "
          "method) or wordnet (the regression with WordNet's senses)");
ABSL_FLAG(bool, unseen_discount, true,
          "unseen_components: discount answers by how much they rest on "
          "estimated scores, as Predict does (false: the model's own "
          "probabilities)");
ABSL_FLAG(std::string, llm_model, "gpt-4o-mini", "Chat model for llm_fewshot");
ABSL_FLAG(std::string, llm_api_key_env, "OPENAI_API_KEY",
          "Environment variable holding the LLM API key (may be unset)");
ABSL_FLAG(std::string, llm_base_url, "",
          "OpenAI-compatible endpoint for llm_fewshot (skipped when empty)");

namespace {

std::vector<int> ParseInts(const std::string& text) {
  std::vector<int> out;
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    int value;
    if (!absl::SimpleAtoi(part, &value)) {
      std::fprintf(stderr, "bad integer list: %s\n", text.c_str());
      std::exit(2);
    }
    out.push_back(value);
  }
  return out;
}

std::vector<std::string> ParseList(const std::string& text) {
  return absl::StrSplit(text, ',', absl::SkipEmpty());
}

}  // namespace

int main(int argc, char** argv) {
  taaco::TuneAllocatorForTraining();
  absl::ParseCommandLine(argc, argv);
  taaco::eval::EvalOptions options;
  options.data_dir = taaco::ResolveDataDir(absl::GetFlag(FLAGS_data_dir));
  options.personas = ParseList(absl::GetFlag(FLAGS_personas));
  options.train_sizes = ParseInts(absl::GetFlag(FLAGS_train_sizes));
  options.split = absl::GetFlag(FLAGS_split) > 0 ? absl::GetFlag(FLAGS_split)
                                                 : absl::GetFlag(FLAGS_folds);
  options.folds = std::min(absl::GetFlag(FLAGS_folds), options.split);
  options.seeds = absl::GetFlag(FLAGS_seeds);
  options.conditions = ParseList(absl::GetFlag(FLAGS_conditions));
  options.threads = absl::GetFlag(FLAGS_threads);
  options.prior_personas = ParseList(absl::GetFlag(FLAGS_prior_personas));
  options.incremental_epochs = absl::GetFlag(FLAGS_incremental_epochs);
  options.promotion_tolerance = absl::GetFlag(FLAGS_promotion_tolerance);
  options.partial_test_states = absl::GetFlag(FLAGS_partial_test_states);
  options.llm_base_url = absl::GetFlag(FLAGS_llm_base_url);
  options.llm_model = absl::GetFlag(FLAGS_llm_model);
  if (const char* key =
          std::getenv(absl::GetFlag(FLAGS_llm_api_key_env).c_str())) {
    options.llm_api_key = key;
  }
  if (absl::GetFlag(FLAGS_quick)) {
    options.personas = {"personaA", "personaB"};
    options.train_sizes = {40};
    options.folds = 1;
    options.seeds = 1;
    options.conditions = {"taaco", "oracle", "rule_based"};
  }
  options.model_config = absl::GetFlag(FLAGS_paper_config)
                             ? taaco::ModelConfig::Paper()
                             : taaco::ModelConfig::Default();
  if (absl::GetFlag(FLAGS_state_augmentation) >= 0) {
    options.model_config.state_augmentation =
        absl::GetFlag(FLAGS_state_augmentation);
  }
  if (absl::GetFlag(FLAGS_max_epochs) >= 0) {
    options.model_config.max_epochs = absl::GetFlag(FLAGS_max_epochs);
  }
  if (absl::GetFlag(FLAGS_ff_width) > 0) {
    options.model_config.ff_width = absl::GetFlag(FLAGS_ff_width);
  }
  if (absl::GetFlag(FLAGS_learning_rate) > 0) {
    options.model_config.learning_rate = absl::GetFlag(FLAGS_learning_rate);
  }
  if (absl::GetFlag(FLAGS_batch_size) > 0) {
    options.model_config.batch_size = absl::GetFlag(FLAGS_batch_size);
  }
  if (const std::string overrides = absl::GetFlag(FLAGS_config_overrides);
      !overrides.empty()) {
    absl::StatusOr<taaco::ModelConfig> config =
        options.model_config.WithOverrides(overrides);
    if (!config.ok()) {
      std::fprintf(stderr, "taaco-eval: --config_overrides: %s\n",
                   std::string(config.status().message()).c_str());
      return 2;
    }
    options.model_config = *config;
  }
  options.plus.calibration = absl::GetFlag(FLAGS_plus_calibration);
  options.plus.calibration_similarity =
      absl::GetFlag(FLAGS_plus_calibration_similarity);
  options.ensemble = absl::GetFlag(FLAGS_ensemble);
  const std::string unseen_estimator = absl::GetFlag(FLAGS_unseen_estimator);
  if (unseen_estimator == "neighbour_mean") {
    options.unseen_estimator = taaco::NeighbourMeanOptions();
  } else if (unseen_estimator == "wordnet") {
    options.unseen_estimator = taaco::WordNetOptions();
  } else if (unseen_estimator != "regression") {
    std::fprintf(stderr,
                 "--unseen_estimator must be regression, neighbour_mean or "
                 "wordnet\n");
    return 2;
  }
  options.unseen_discount = absl::GetFlag(FLAGS_unseen_discount);
  options.active_strategy = absl::GetFlag(FLAGS_active_strategy);
  options.active_inner_validation =
      absl::GetFlag(FLAGS_active_inner_validation);
  options.active_settle = absl::GetFlag(FLAGS_active_settle);
  options.active_spaced = absl::GetFlag(FLAGS_active_spaced);
  if (options.active_strategy != "margin" &&
      options.active_strategy != "entropy" &&
      options.active_strategy != "coverage" &&
      options.active_strategy != "first") {
    std::fprintf(stderr,
                 "--active_strategy must be margin, entropy, coverage or "
                 "first\n");
    return 2;
  }
  if (absl::GetFlag(FLAGS_split) == 0 && options.split < 2) {
    std::fprintf(stderr,
                 "--folds alone is the number of folds (2-10); one fold of "
                 "five is --split=5 --folds=1\n");
    return 2;
  }
  if (options.split < 2 || options.split > 10 || options.folds < 1 ||
      options.seeds < 1 || options.train_sizes.empty() ||
      *std::min_element(options.train_sizes.begin(),
                        options.train_sizes.end()) < 0 ||
      options.incremental_epochs < 1) {
    std::fprintf(stderr,
                 "--split must be 2-10, --folds >= 1, --seeds >= 1, "
                 "--train_sizes non-empty "
                 "and >= 0, --incremental_epochs >= 1\n");
    return 2;
  }
  std::fprintf(stderr, "taaco-eval: data %s, config %s\n",
               options.data_dir.c_str(),
               options.model_config.ToString().c_str());

  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](int done, int total) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    const double eta = done > 0 ? elapsed / done * (total - done) : 0;
    const int width = 30;
    const int filled = total > 0 ? width * done / total : width;
    std::fprintf(stderr, "\r[%s%s] %d/%d  elapsed %.0fs  ETA %.0fs ",
                 std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), done, total, elapsed,
                 eta);
    if (done == total) std::fprintf(stderr, "\n");
  };
  absl::StatusOr<taaco::eval::EvalResult> result =
      taaco::eval::RunEvaluation(options, progress);
  if (!result.ok()) {
    std::fprintf(stderr, "taaco-eval: %s\n",
                 result.status().ToString().c_str());
    return 1;
  }
  const nlohmann::json report = taaco::eval::ResultToJson(*result, options);
  std::cout << taaco::eval::MarkdownReport(report, options);
  std::cout << absl::StrFormat("\nwall time: %.1f s\n", result->wall_seconds);
  if (const std::string path = absl::GetFlag(FLAGS_json_out); !path.empty()) {
    std::ofstream out(path);
    out << report.dump(1) << "\n";
    if (!out) {
      std::fprintf(stderr, "taaco-eval: cannot write %s\n", path.c_str());
      return 1;
    }
  }
  if (const std::string dir = absl::GetFlag(FLAGS_plots_dir); !dir.empty()) {
    if (absl::Status status = taaco::eval::WritePlots(report, options, dir);
        !status.ok()) {
      std::fprintf(stderr, "taaco-eval: %s\n", status.ToString().c_str());
      return 1;
    }
  }
  return 0;
}
