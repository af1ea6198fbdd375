#include "tools/eval/sequential_training.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/promotion_check.h"
#include "common/core/model/question_ranking.h"
#include "common/core/model/served_model.h"
#include "common/util/status_macros.h"
#include "common/util/text_normalization.h"

namespace taaco::eval {
namespace {

// taaco_active's score of one candidate task under `model`: its most
// uncertain situation (every state variable false, or one true) by the
// strategy's measure; larger is asked first.
absl::StatusOr<double> QuestionValue(const ServedModel& model,
                                     const TaskFeedback& candidate,
                                     const Vocabulary& vocabulary,
                                     const ConceptScoreTable& scores,
                                     const std::string& strategy) {
  std::vector<SituationAnswer> answers;
  RETURN_IF_ERROR(AnswerSituations(
      0, static_cast<int>(vocabulary.state_variables.size()),
      [&](const std::vector<StateValue>& state)
          -> absl::StatusOr<std::array<double, kNumAdaptations>> {
        ASSIGN_OR_RETURN(const Prediction prediction,
                         model.Predict(candidate.task, state, scores, 1));
        return prediction.probabilities;
      },
      answers));
  if (strategy == "entropy") {
    double most = 0;
    for (const SituationAnswer& answer : answers) {
      double entropy = 0;
      for (double p : answer.probabilities) {
        if (p > 0) entropy -= p * std::log(p);
      }
      most = std::max(most, entropy);
    }
    return most;
  }
  return RankQuestions(answers, 1).front().uncertainty;
}

}  // namespace

// taaco_incremental: the tasks arrive one at a time, each followed by a
// warm retrain over all of them so far; the retrains' seconds go to
// `record`, and so does what PromotionCheck (at `tolerance`) would have
// promoted, judged on `test_points`.
absl::Status TrainIncrementally(ModelTrainer& trainer,
                                const std::vector<TaskFeedback>& training,
                                const Vocabulary& vocabulary,
                                const ConceptScoreTable& scores, int epochs,
                                const std::vector<Datapoint>& test_points,
                                double tolerance, const ModelConfig& config,
                                const TextEmbedder& embedder,
                                RunRecord& record) {
  std::vector<TaskFeedback> arrived;
  std::unique_ptr<const ServedModel> serving;
  ReplayFigures serving_test;
  RunRecord::Promotions& promotions = record.promotions;
  for (const TaskFeedback& task : training) {
    arrived.push_back(task);
    ASSIGN_OR_RETURN(const std::vector<Datapoint> points,
                     ExpandForTraining(arrived, vocabulary));
    const auto start = std::chrono::steady_clock::now();
    RETURN_IF_ERROR(trainer
                        .Train(points, scores, DefaultStateConflicts(),
                               {.from_current_weights = true, .epochs = epochs})
                        .status());
    record.retrain_seconds.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count());
    ASSIGN_OR_RETURN(std::unique_ptr<const ServedModel> last,
                     ServedModel::FromSnapshot(trainer.snapshot(), &embedder));
    ASSIGN_OR_RETURN(
        const ReplayFigures last_test,
        PromotionCheck::Replay(*last, test_points, vocabulary, scores));
    bool promote = true;
    if (serving != nullptr) {
      ASSIGN_OR_RETURN(const std::vector<Datapoint> replay,
                       PromotionCheck::ReplayPoints(arrived, vocabulary));
      ASSIGN_OR_RETURN(const PromotionCheck::Verdict verdict,
                       PromotionCheck::Decide(*last, serving.get(), replay,
                                              scores, tolerance));
      promote = verdict.promote;
      ++promotions.checks;
      if (!promote) {
        ++promotions.rejected_first;
        // As personalization does: once more from scratch, another seed.
        ModelConfig retry_config = config;
        retry_config.seed = config.seed + 7919;
        ASSIGN_OR_RETURN(
            std::unique_ptr<ModelTrainer> retry,
            ModelTrainer::Create(retry_config, vocabulary, embedder));
        RETURN_IF_ERROR(
            retry->Train(points, scores, DefaultStateConflicts()).status());
        ASSIGN_OR_RETURN(
            std::unique_ptr<const ServedModel> retried,
            ServedModel::FromSnapshot(retry->snapshot(), &embedder));
        ASSIGN_OR_RETURN(const PromotionCheck::Verdict second,
                         PromotionCheck::Decide(*retried, serving.get(), replay,
                                                scores, tolerance));
        ASSIGN_OR_RETURN(
            const ReplayFigures retried_test,
            PromotionCheck::Replay(*retried, test_points, vocabulary, scores));
        if (second.promote) {
          promotions.promoted_worse +=
              retried_test.correct < serving_test.correct;
          serving = std::move(retried);
          serving_test = retried_test;
        } else {
          ++promotions.rejected;
          promotions.rejected_better +=
              last_test.correct > serving_test.correct;
        }
      } else {
        promotions.promoted_worse += last_test.correct < serving_test.correct;
      }
    }
    if (promote) {
      serving = std::move(last);
      serving_test = last_test;
    }
    promotions.final_accuracy = last_test.accuracy();
    promotions.final_prohibited = last_test.prohibited;
  }
  promotions.gated_accuracy = serving_test.accuracy();
  promotions.gated_prohibited = serving_test.prohibited;
  return absl::OkStatus();
}

// taaco_active: from the trainer's current model (the prior's weights, or
// a fresh network), `count` tasks are chosen from `pool` one at a time by
// the strategy, each followed by a warm retrain over all chosen so far.
absl::Status TrainActively(
    ModelTrainer& trainer, const std::vector<TaskFeedback>& pool, int count,
    const Vocabulary& vocabulary, const ConceptScoreTable& scores,
    const EvalOptions& options, const TextEmbedder& embedder, RunRecord& record,
    const std::function<absl::StatusOr<std::unique_ptr<ModelTrainer>>()>*
        settled_from) {
  std::unique_ptr<ModelTrainer> settled;
  std::vector<bool> taken(pool.size(), false);
  std::vector<TaskFeedback> arrived;
  // coverage: the components (normalized texts, by type) already answered.
  absl::flat_hash_set<std::string> covered;
  auto components = [](const Task& task) {
    std::vector<std::string> keys = {
        absl::StrCat("a:", NormalizeText(task.action)),
        absl::StrCat("v:", NormalizeText(task.activity))};
    for (const std::string& object : task.objects) {
      keys.push_back(absl::StrCat("o:", NormalizeText(object)));
    }
    for (const std::string& location : task.locations) {
      keys.push_back(absl::StrCat("l:", NormalizeText(location)));
    }
    return keys;
  };
  for (int step = 0; step < count && step < static_cast<int>(pool.size());
       ++step) {
    int next = -1;
    if (options.active_strategy == "first") {
      next = step;
    } else if (options.active_strategy == "coverage") {
      int most = -1;
      for (size_t i = 0; i < pool.size(); ++i) {
        if (taken[i]) continue;
        int unseen = 0;
        for (const std::string& key : components(pool[i].task)) {
          unseen += covered.contains(key) ? 0 : 1;
        }
        if (unseen > most) {  // ties: the earlier task
          most = unseen;
          next = static_cast<int>(i);
        }
      }
    } else {
      ASSIGN_OR_RETURN(
          std::unique_ptr<const ServedModel> model,
          ServedModel::FromSnapshot(
              (settled != nullptr ? *settled : trainer).snapshot(), &embedder));
      double best = -1;
      for (size_t i = 0; i < pool.size(); ++i) {
        if (taken[i]) continue;
        ASSIGN_OR_RETURN(const double value,
                         QuestionValue(*model, pool[i], vocabulary, scores,
                                       options.active_strategy));
        if (value > best) {  // ties: the earlier task
          best = value;
          next = static_cast<int>(i);
        }
      }
    }
    taken[next] = true;
    for (const std::string& key : components(pool[next].task)) {
      covered.insert(key);
    }
    record.chosen_tasks.push_back(next);
    arrived.push_back(pool[next]);
    ASSIGN_OR_RETURN(const std::vector<Datapoint> points,
                     ExpandForTraining(arrived, vocabulary));
    const auto start = std::chrono::steady_clock::now();
    RETURN_IF_ERROR(trainer
                        .Train(points, scores, DefaultStateConflicts(),
                               {.from_current_weights = true,
                                .epochs = options.incremental_epochs})
                        .status());
    record.retrain_seconds.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count());
    // (Only the model-based strategies pick with it.)
    if (settled_from != nullptr && step + 1 < count &&
        options.active_strategy != "first" &&
        options.active_strategy != "coverage") {
      ASSIGN_OR_RETURN(settled, (*settled_from)());
      RETURN_IF_ERROR(settled
                          ->Train(points, scores, DefaultStateConflicts(),
                                  {.from_current_weights = true})
                          .status());
    }
  }
  return absl::OkStatus();
}

}  // namespace taaco::eval
