#include "tools/eval/evaluation_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/types/span.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/llm/openai_client.h"
#include "common/util/status_macros.h"
#include "common/util/text_normalization.h"
#include "tools/eval/llm_fewshot_baseline.h"
#include "tools/eval/population_prior.h"
#include "tools/eval/rule_based_baseline.h"
#include "tools/eval/score_calibration.h"
#include "tools/eval/sequential_training.h"

namespace taaco::eval {
namespace {

// Test states are drawn from this seed (plus the fold), identical for every
// condition, training seed and feedback budget.
constexpr uint64_t kTestStateSeed = 20240;

struct PersonaData {
  std::string name;
  Vocabulary vocabulary;
  std::vector<TaskFeedback> feedback;
  ConceptScoreTable oracle_scores;
};

bool SamePair(const ConceptPair& a, const ConceptPair& b, bool item_only) {
  return a.type == b.type && NormalizeText(a.item) == NormalizeText(b.item) &&
         (item_only ||
          NormalizeText(a.concept_text) == NormalizeText(b.concept_text));
}

bool ExplanationCorrect(const ExplanationItem& explanation,
                        const Datapoint& point, const Vocabulary& vocabulary) {
  if (explanation.is_state) {
    return point.trigger_state >= 0 &&
           vocabulary.StateIndex(explanation.state_variable) ==
               point.trigger_state;
  }
  // No-concepts explanations name a component only.
  const bool item_only = explanation.pair.concept_text.empty();
  return std::any_of(point.explanations.begin(), point.explanations.end(),
                     [&](const ConceptPair& truth) {
                       return SamePair(explanation.pair, truth, item_only);
                     });
}

// Every pair the persona names anywhere (supporting or opposing) scores 1:
// the paper's "oracle commonsense".
ConceptScoreTable NamedPairsToOne(const ConceptScoreTable& base,
                                  const std::vector<TaskFeedback>& feedback) {
  ConceptScoreTable table = base;
  for (const TaskFeedback& task : feedback) {
    for (const PreferenceLevel& level : task.levels) {
      for (const auto* list :
           {&level.explanations, &level.opposing_explanations}) {
        for (const ConceptPair& pair : *list) {
          table.Set(pair.type, pair.item, pair.concept_text, 1.0);
        }
      }
    }
  }
  return table;
}

// unseen_components: what a robot with no LLM sees for wording nobody
// rated. Every component of a test task that no task of the fold's training
// pool names loses its ratings; concept-scoring's estimator, built from the
// ratings left, answers for it as it answers a miss. `uncertainty` gets each
// estimated pair's uncertainty by ConceptScoreTable::Key.
ConceptScoreTable EstimateUnseenComponents(
    const ConceptScoreTable& rated_table,
    const std::vector<RatedComponentScore>& ratings,
    const std::vector<TaskFeedback>& train_pool,
    const std::vector<TaskFeedback>& test_tasks, const Vocabulary& vocabulary,
    const ScoreEstimatorOptions& estimator_options,
    absl::flat_hash_map<std::string, double>& uncertainty) {
  auto component_key = [](ComponentType type, absl::string_view item) {
    return absl::StrCat(static_cast<int>(type), ":", NormalizeText(item));
  };
  absl::flat_hash_set<std::string> seen, unseen;
  for (const TaskFeedback& task : train_pool) {
    for (ComponentType type : kAllComponentTypes) {
      for (const std::string& item : task.task.Items(type)) {
        seen.insert(component_key(type, item));
      }
    }
  }
  for (const TaskFeedback& task : test_tasks) {
    for (ComponentType type : kAllComponentTypes) {
      for (const std::string& item : task.task.Items(type)) {
        const std::string key = component_key(type, item);
        if (!seen.contains(key)) unseen.insert(key);
      }
    }
  }
  std::vector<RatedComponentScore> kept;
  kept.reserve(ratings.size());
  for (const RatedComponentScore& rating : ratings) {
    if (!unseen.contains(component_key(rating.type, rating.component))) {
      kept.push_back(rating);
    }
  }
  ScoreEstimator estimator(estimator_options);
  estimator.Build(kept);
  ConceptScoreTable table = rated_table;
  for (const TaskFeedback& task : test_tasks) {
    for (ComponentType type : kAllComponentTypes) {
      for (const std::string& item : task.task.Items(type)) {
        if (!unseen.contains(component_key(type, item))) continue;
        const std::string normalized = NormalizeText(item);
        const ScoreEstimator::Query query = estimator.Prepare(type, normalized);
        for (const std::string& concept_text : vocabulary.ConceptsOf(type)) {
          const ScoreEstimate estimate =
              estimator.Estimate(query, NormalizeText(concept_text));
          table.Set(type, item, concept_text, estimate.score);
          uncertainty[ConceptScoreTable::Key(type, item, concept_text)] =
              estimate.uncertainty;
        }
      }
    }
  }
  return table;
}

struct Job {
  const PersonaData* persona;
  int fold;
  int seed;
  int train_size;
  std::string condition;
};

absl::StatusOr<RunRecord> RunJob(
    const Job& job, const EvalOptions& options,
    const ConceptScoreTable& gpt4_scores,
    const std::vector<RatedComponentScore>& gpt4_ratings,
    const HashedNgramEmbedder& embedder, PopulationPriors& priors) {
  const PersonaData& persona = *job.persona;
  RunRecord record;
  record.persona = persona.name;
  record.fold = job.fold;
  record.seed = job.seed;
  record.train_size = job.train_size;
  record.condition = job.condition;

  std::vector<TaskFeedback> train_pool, test_tasks;
  for (size_t i = 0; i < persona.feedback.size(); ++i) {
    (static_cast<int>(i % options.split) == job.fold ? test_tasks : train_pool)
        .push_back(persona.feedback[i]);
  }
  if (job.condition == "taaco_active" && options.active_inner_validation) {
    // Tested on a quarter of the training pool, never on the test fold.
    std::vector<TaskFeedback> pool, validation;
    for (size_t i = 0; i < train_pool.size(); ++i) {
      (i % 4 == 3 ? validation : pool).push_back(train_pool[i]);
    }
    train_pool = std::move(pool);
    test_tasks = std::move(validation);
  }
  std::vector<TaskFeedback> training(
      train_pool.begin(),
      train_pool.begin() + std::min<size_t>(job.train_size, train_pool.size()));
  record.train_tasks = static_cast<int>(training.size());
  absl::StatusOr<std::vector<Datapoint>> train_points =
      ExpandForTraining(training, persona.vocabulary);
  if (!train_points.ok()) return train_points.status();
  record.train_datapoints = static_cast<int>(train_points->size());
  absl::StatusOr<std::vector<Datapoint>> test_points =
      options.partial_test_states
          ? ExpandForTraining(test_tasks, persona.vocabulary)
          : ExpandForTesting(test_tasks, persona.vocabulary,
                             DefaultStateConflicts(),
                             kTestStateSeed + job.fold);
  if (!test_points.ok()) return test_points.status();

  if (job.condition == "rule_based") {
    RuleBasedBaseline baseline(training, persona.vocabulary);
    std::mt19937_64 rng(job.seed);
    for (const Datapoint& point : *test_points) {
      const RuleBasedBaseline::Decision decision =
          baseline.Decide(point.task, point.state, rng);
      Outcome outcome{point.label, decision.adaptation, point.HasExplanation(),
                      false};
      if (decision.matched) {
        ExplanationItem explanation;
        explanation.pair = {decision.explanation.type,
                            decision.explanation.item,
                            decision.explanation.concept_text};
        outcome.explanation_correct =
            ExplanationCorrect(explanation, point, persona.vocabulary);
      }
      record.outcomes.push_back(outcome);
    }
    record.metrics = ComputeMetrics(record.outcomes);
    return record;
  }

  if (job.condition == "llm_fewshot") {
    OpenAiClientOptions client_options;
    client_options.base_url = options.llm_base_url;
    client_options.model = options.llm_model;
    client_options.api_key = options.llm_api_key;
    client_options.request_timeout = absl::Seconds(options.llm_timeout_seconds);
    OpenAiClient client(client_options);
    LlmFewShotBaseline baseline(&client, persona.vocabulary, training);
    for (const Datapoint& point : *test_points) {
      absl::StatusOr<LlmFewShotBaseline::Decision> decision =
          baseline.Decide(point.task, point.state);
      if (!decision.ok()) {
        return absl::Status(
            decision.status().code(),
            absl::StrCat("llm_fewshot: ", decision.status().message()));
      }
      Outcome outcome{point.label, decision->adaptation, point.HasExplanation(),
                      false};
      if (decision->explanation.has_value()) {
        outcome.explanation_correct = ExplanationCorrect(
            *decision->explanation, point, persona.vocabulary);
      }
      record.outcomes.push_back(outcome);
    }
    record.metrics = ComputeMetrics(record.outcomes);
    return record;
  }

  ModelConfig config = options.model_config;
  config.seed = 1000 * job.seed + 17;
  const ConceptScoreTable* scores = &gpt4_scores;
  ConceptScoreTable calibrated;
  int ensemble = std::max(1, options.ensemble);
  if (job.condition == "oracle") {
    scores = &persona.oracle_scores;
  } else if (job.condition == "no_concepts") {
    config.use_concepts = false;
  } else if (job.condition == "no_concept_training") {
    config.explanation_weight = 0;
  } else if (job.condition == "taaco_plus") {
    if (options.plus.calibration) {
      calibrated =
          CalibrateScores(gpt4_scores, training, test_tasks,
                          options.plus.calibration_similarity, embedder);
      scores = &calibrated;
    }
  } else if (job.condition != "taaco" && job.condition != "taaco_prior" &&
             job.condition != "taaco_incremental" &&
             job.condition != "taaco_active" &&
             job.condition != "unseen_components") {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown condition ", job.condition));
  }

  std::vector<std::unique_ptr<const ServedModel>> models;
  const auto start = std::chrono::steady_clock::now();
  double train_accuracy = 0;
  for (int e = 0; e < ensemble; ++e) {
    ModelConfig member = config;
    member.seed = config.seed + 7919 * e;
    std::unique_ptr<ModelTrainer> trainer;
    if (job.condition == "taaco_prior" || job.condition == "taaco_active") {
      ASSIGN_OR_RETURN(const ModelSnapshot* prior,
                       priors.Get(persona.name, job.seed));
      ASSIGN_OR_RETURN(
          trainer, ModelTrainer::FromPrior(*prior, member, persona.vocabulary,
                                           embedder));
    } else {
      ASSIGN_OR_RETURN(
          trainer, ModelTrainer::Create(member, persona.vocabulary, embedder));
    }
    if (job.condition == "taaco_active") {
      const std::function<absl::StatusOr<std::unique_ptr<ModelTrainer>>()>
          from_prior = [&]() -> absl::StatusOr<std::unique_ptr<ModelTrainer>> {
        ASSIGN_OR_RETURN(const ModelSnapshot* prior,
                         priors.Get(persona.name, job.seed));
        return ModelTrainer::FromPrior(*prior, member, persona.vocabulary,
                                       embedder);
      };
      // An ensemble's later members are trained on the first member's
      // picks: the ensemble asks once.
      if (e == 0) {
        RETURN_IF_ERROR(TrainActively(
            *trainer, train_pool, job.train_size, persona.vocabulary, *scores,
            options, embedder, record,
            options.active_spaced ? &from_prior : nullptr));
      } else if (!options.active_settle) {
        return absl::InvalidArgumentError(
            "taaco_active: an ensemble needs --active_settle");
      }
      if (options.active_settle && !record.chosen_tasks.empty()) {
        // The asked tasks trained in full from the prior, as taaco_prior
        // trains the first N.
        std::vector<TaskFeedback> asked;
        for (int chosen : record.chosen_tasks) {
          asked.push_back(train_pool[chosen]);
        }
        ASSIGN_OR_RETURN(const std::vector<Datapoint> asked_points,
                         ExpandForTraining(asked, persona.vocabulary));
        ASSIGN_OR_RETURN(trainer, from_prior());
        ASSIGN_OR_RETURN(
            const TrainingReport report,
            trainer->Train(asked_points, *scores, DefaultStateConflicts(),
                           {.from_current_weights = true}));
        train_accuracy += report.train_accuracy / ensemble;
      }
    } else if (job.condition == "taaco_incremental") {
      RETURN_IF_ERROR(TrainIncrementally(
          *trainer, training, persona.vocabulary, *scores,
          options.incremental_epochs, *test_points, options.promotion_tolerance,
          member, embedder, record));
    } else if (!train_points->empty()) {
      // N = 0 answers with the model as it starts: the prior's weights, or
      // an untrained network.
      ASSIGN_OR_RETURN(
          const TrainingReport report,
          trainer->Train(
              *train_points, *scores, DefaultStateConflicts(),
              {.from_current_weights = job.condition == "taaco_prior"}));
      train_accuracy += report.train_accuracy / ensemble;
    }
    absl::StatusOr<std::unique_ptr<const ServedModel>> served =
        ServedModel::FromSnapshot(trainer->snapshot(), &embedder);
    if (!served.ok()) return served.status();
    models.push_back(*std::move(served));
  }
  record.train_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  record.train_accuracy = train_accuracy;

  // Trained on rated scores like taaco; tested with the unseen components'
  // scores estimated.
  ConceptScoreTable estimated_table;
  absl::flat_hash_map<std::string, double> uncertainty;
  if (job.condition == "unseen_components") {
    estimated_table = EstimateUnseenComponents(
        gpt4_scores, gpt4_ratings, train_pool, test_tasks, persona.vocabulary,
        options.unseen_estimator, uncertainty);
    scores = &estimated_table;
  }
  int64_t test_pairs = 0, estimated_pairs = 0;
  double estimated_share = 0;
  for (const Datapoint& point : *test_points) {
    std::array<double, 4> probabilities{};
    std::optional<ExplanationItem> top;
    double top_probability = -1;
    for (const auto& model : models) {
      absl::StatusOr<Prediction> prediction;
      if (uncertainty.empty()) {
        prediction = model->Predict(point.task, point.state, *scores, 1);
      } else {
        // As personalization answers: scores by position, with each
        // estimate's uncertainty.
        std::vector<double> pair_scores, pair_uncertainty;
        for (const ConceptPair& pair : model->RequiredScores(point.task)) {
          const std::string key =
              ConceptScoreTable::Key(pair.type, pair.item, pair.concept_text);
          pair_scores.push_back(
              scores->Find(pair.type, pair.item, pair.concept_text)
                  .value_or(0.5));
          auto it = uncertainty.find(key);
          pair_uncertainty.push_back(it == uncertainty.end() ? 0 : it->second);
          ++test_pairs;
          estimated_pairs += it == uncertainty.end() ? 0 : 1;
        }
        prediction = model->Predict(
            point.task, point.state, pair_scores, 1,
            options.unseen_discount ? absl::Span<const double>(pair_uncertainty)
                                    : absl::Span<const double>());
        if (prediction.ok()) {
          estimated_share += prediction->estimated_share / models.size();
        }
      }
      if (!prediction.ok()) return prediction.status();
      for (int c = 0; c < 4; ++c) {
        probabilities[c] += prediction->probabilities[c] / models.size();
      }
      // The ensemble's explanation: the most confident member's top token.
      if (!prediction->explanations.empty() &&
          prediction->explanations[0].probability > top_probability) {
        top_probability = prediction->explanations[0].probability;
        top = prediction->explanations[0];
      }
    }
    const int best = static_cast<int>(
        std::max_element(probabilities.begin(), probabilities.end()) -
        probabilities.begin());
    Outcome outcome{point.label, static_cast<Adaptation>(best),
                    point.HasExplanation(), false};
    if (top.has_value()) {
      outcome.explanation_correct =
          ExplanationCorrect(*top, point, persona.vocabulary);
    }
    record.outcomes.push_back(outcome);
    record.probabilities.push_back(probabilities);
  }
  if (!uncertainty.empty() && !test_points->empty()) {
    record.estimated_pairs =
        test_pairs > 0 ? static_cast<double>(estimated_pairs) / test_pairs : 0;
    record.estimated_share = estimated_share / test_points->size();
  }
  record.metrics = ComputeMetrics(record.outcomes);
  return record;
}

}  // namespace

absl::StatusOr<EvalResult> RunEvaluation(
    const EvalOptions& options, const std::function<void(int, int)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  EvalResult result;
  TaacoDataset dataset(options.data_dir);
  absl::StatusOr<ConceptScoreTable> gpt4_scores = dataset.LoadScoreTable();
  if (!gpt4_scores.ok()) return gpt4_scores.status();
  std::vector<RatedComponentScore> gpt4_ratings;
  if (std::find(options.conditions.begin(), options.conditions.end(),
                "unseen_components") != options.conditions.end()) {
    ASSIGN_OR_RETURN(gpt4_ratings, dataset.LoadRatedScores());
  }
  // The evaluated personas, then prior contributors not among them.
  std::vector<std::string> names = options.personas;
  for (const std::string& name : options.prior_personas) {
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      names.push_back(name);
    }
  }
  std::vector<std::unique_ptr<PersonaData>> personas;
  for (const std::string& name : names) {
    auto persona = std::make_unique<PersonaData>();
    persona->name = name;
    absl::StatusOr<Vocabulary> vocabulary = dataset.LoadPersonaVocabulary(name);
    if (!vocabulary.ok()) return vocabulary.status();
    persona->vocabulary = *std::move(vocabulary);
    absl::StatusOr<std::vector<TaskFeedback>> feedback =
        dataset.LoadPersonaFeedback(name);
    if (!feedback.ok()) return feedback.status();
    persona->feedback = *std::move(feedback);
    persona->oracle_scores = NamedPairsToOne(*gpt4_scores, persona->feedback);
    personas.push_back(std::move(persona));
  }

  std::vector<Job> jobs;
  for (const std::string& condition : options.conditions) {
    if (condition == "llm_fewshot" && options.llm_base_url.empty()) {
      result.skipped.emplace_back(
          condition, "no LLM endpoint configured (--llm_base_url)");
      continue;
    }
    for (const auto& persona : personas) {
      if (std::find(options.personas.begin(), options.personas.end(),
                    persona->name) == options.personas.end()) {
        continue;
      }
      for (int fold = 0; fold < options.folds; ++fold) {
        for (int train_size : options.train_sizes) {
          // The rule-based baseline has no training seed; the LLM is asked
          // at temperature 0.
          const int seeds =
              condition == "rule_based" || condition == "llm_fewshot"
                  ? 1
                  : options.seeds;
          for (int seed = 0; seed < seeds; ++seed) {
            jobs.push_back({persona.get(), fold, seed, train_size, condition});
          }
        }
      }
    }
  }
  // Longest jobs first keeps both workers busy to the end.
  std::stable_sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) {
    return a.train_size > b.train_size;
  });

  const HashedNgramEmbedder embedder;
  std::vector<PriorContributor> contributors;
  for (const auto& persona : personas) {
    if (options.prior_personas.empty() ||
        std::find(options.prior_personas.begin(), options.prior_personas.end(),
                  persona->name) != options.prior_personas.end()) {
      contributors.push_back(
          {persona->name, &persona->vocabulary, &persona->feedback});
    }
  }
  PopulationPriors priors(std::move(contributors), options.model_config,
                          *gpt4_scores, embedder);
  std::vector<absl::StatusOr<RunRecord>> records(jobs.size(),
                                                 absl::UnknownError("not run"));
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  auto worker = [&] {
    for (size_t i = next++; i < jobs.size(); i = next++) {
      records[i] = RunJob(jobs[i], options, *gpt4_scores, gpt4_ratings,
                          embedder, priors);
      const int finished = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(finished, static_cast<int>(jobs.size()));
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < std::max(1, options.threads); ++t)
    threads.emplace_back(worker);
  for (std::thread& thread : threads) thread.join();
  for (auto& record : records) {
    if (!record.ok()) return record.status();
    result.runs.push_back(*std::move(record));
  }
  result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return result;
}

}  // namespace taaco::eval
