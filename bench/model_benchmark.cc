// Training and inference speed of the core model on personaA's data.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <thread>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "absl/types/span.h"
#include "benchmark/benchmark.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/model/float_network_prediction.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/promotion_check.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/util/allocator_tuning.h"
#include "common/util/data_dir.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

struct PersonaFixture {
  Vocabulary vocabulary;
  std::vector<TaskFeedback> feedback;
  ConceptScoreTable scores;
  std::vector<Datapoint> train_points;
  std::vector<Datapoint> test_points;
};

const PersonaFixture& PersonaA() {
  static const PersonaFixture* fixture = [] {
    auto* f = new PersonaFixture;
    TaacoDataset dataset(ResolveDataDir(""));
    f->vocabulary = *dataset.LoadPersonaVocabulary("personaA");
    f->feedback = *dataset.LoadPersonaFeedback("personaA");
    f->scores = *dataset.LoadScoreTable();
    std::vector<TaskFeedback> train(f->feedback.begin(),
                                    f->feedback.begin() + 40);
    std::vector<TaskFeedback> test(f->feedback.begin() + 40, f->feedback.end());
    f->train_points = *ExpandForTraining(train, f->vocabulary);
    f->test_points =
        *ExpandForTesting(test, f->vocabulary, DefaultStateConflicts(), 1);
    return f;
  }();
  return *fixture;
}

// Multiply-adds count 2 FLOPs. The network's arithmetic for one sample of
// `tokens` tokens (<OUT> included): the embedding's score MLP, layer 1 over
// every row, the last layer's keys and values over every row but queries,
// attention output and feed-forward for <OUT> only, and the head.
double ForwardFlops(const ModelConfig& config, int tokens) {
  const double d = 3.0 * config.part_width, f = config.ff_width, t = tokens;
  double flops = t * 2 * (16 + 16.0 * config.part_width);  // score MLP
  for (int layer = 0; layer < config.layers; ++layer) {
    const double queries = layer + 1 == config.layers ? 1 : t;
    flops += 2 * t * d * d * 2;        // keys and values
    flops += 2 * queries * d * d * 2;  // queries and output projection
    flops += 2 * queries * t * d * 2;  // scores and weighted values
    flops += 2 * queries * d * f * 2;  // feed-forward
  }
  return flops + 2 * d * d + 2 * d * 4;  // head
}

// What Predict's packed network (InferenceNetwork) computes for one sample
// with `distinct_scores` different score values: the score MLP and the
// first layer's score-part projection once per distinct score (the other
// parts' projections are precomputed), the middle layers in full, and the
// last layer's attention taken over the input rows for <OUT> alone.
double PackedForwardFlops(const ModelConfig& config, int tokens,
                          int distinct_scores) {
  const double d = 3.0 * config.part_width, f = config.ff_width, t = tokens,
               p = config.part_width, s = distinct_scores;
  double flops = s * 2 * (16 + 16.0 * p);  // score MLP
  for (int layer = 0; layer < config.layers; ++layer) {
    if (layer + 1 == config.layers) {
      flops += 2 * d * d * 5;                 // query, key fold, values, output
      flops += 2 * t * d * config.heads * 2;  // scores and weighted input
      flops += 2 * d * f * 2;                 // feed-forward
      continue;
    }
    flops += layer == 0 ? 2 * s * p * 3 * d : 2 * t * d * 3 * d;  // q, k, v
    flops += 2 * t * t * d * 2;  // scores and weighted values
    flops += 2 * t * d * d;      // output projection
    flops += 2 * t * d * f * 2;  // feed-forward
  }
  return flops + 2 * d * d + 2 * d * 4;  // head
}

// The concept-text projection (rows x text_dim -> part), once per batch.
double TextProjectionFlops(const ModelConfig& config, int text_rows,
                           int text_dim) {
  return 2.0 * text_rows * text_dim * config.part_width;
}

double& MeasuredPeakFlops() {
  static double peak = 0;
  return peak;
}

// One core's float GEMM peak with Eigen at a cache-friendly size: the
// yardstick for the fractions the model benchmarks report.
void BM_GemmPeak(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Eigen::MatrixXf a = Eigen::MatrixXf::Random(n, n);
  const Eigen::MatrixXf b = Eigen::MatrixXf::Random(n, n);
  Eigen::MatrixXf c(n, n);
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  const double flops = 2.0 * n * n * n * state.iterations();
  state.counters["GFLOPs"] = flops / seconds / 1e9;
  MeasuredPeakFlops() = std::max(MeasuredPeakFlops(), flops / seconds);
}
BENCHMARK(BM_GemmPeak)->Arg(384)->Unit(benchmark::kMillisecond)->MinTime(1.0);

void BM_TrainFortyTasks(benchmark::State& state, bool paper) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  ModelConfig config = paper ? ModelConfig::Paper() : ModelConfig::Default();
  double accuracy = 0;
  double flops = 0, seconds = 0;
  for (auto _ : state) {
    auto model = ModelTrainer::Create(config, persona.vocabulary, embedder);
    const auto start = std::chrono::steady_clock::now();
    auto report = (*model)->Train(persona.train_points, persona.scores);
    seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    accuracy = report->train_accuracy;
    state.counters["epochs"] = report->epochs;
    // Backward costs about twice the forward; the text projection runs once
    // per batch.
    double epoch = 0;
    for (const Datapoint& point : persona.train_points) {
      const int tokens =
          static_cast<int>(
              (*model)->featurizer().RequiredScores(point.task).size()) +
          1 + static_cast<int>(persona.vocabulary.state_variables.size());
      epoch += 3 * ForwardFlops(config, tokens);
    }
    const int batches =
        static_cast<int>((persona.train_points.size() + config.batch_size - 1) /
                         config.batch_size);
    epoch += 3.0 * batches *
             TextProjectionFlops(config, persona.vocabulary.TotalConcepts(),
                                 embedder.dimension());
    flops += epoch * report->epochs;
  }
  state.counters["datapoints"] = persona.train_points.size();
  state.counters["train_accuracy"] = accuracy;
  state.counters["GFLOPs"] = flops / seconds / 1e9;
  if (MeasuredPeakFlops() > 0) {
    state.counters["fraction_of_gemm_peak"] =
        flops / seconds / MeasuredPeakFlops();
  }
}
BENCHMARK_CAPTURE(BM_TrainFortyTasks, default_config, false)
    ->Unit(benchmark::kSecond)
    ->Iterations(3);
BENCHMARK_CAPTURE(BM_TrainFortyTasks, paper_config, true)
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

// What a retrain costs after one new piece of feedback when it continues
// from the current model: personaA's first 40 tasks arrive one at a time,
// each followed by a warm retrain over all of them so far (15 epochs, the
// evaluation's taaco_incremental default). Reports the median and p90
// and slowest retrain, the promotion check after each (the replay of the
// feedback so far on the new model and the one before it) and its ratio to
// the retrain, and, for scale, one training of all 40 from scratch in the
// run.
void BM_WarmRetrainReplay(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  constexpr int kEpochs = 15;
  std::vector<double> retrains, checks, check_ratios;
  for (auto _ : state) {
    auto trainer = *ModelTrainer::Create(ModelConfig::Default(),
                                         persona.vocabulary, embedder);
    std::unique_ptr<const ServedModel> serving;
    std::vector<TaskFeedback> arrived;
    for (int t = 0; t < 40; ++t) {
      arrived.push_back(persona.feedback[t]);
      const std::vector<Datapoint> points =
          *ExpandForTraining(arrived, persona.vocabulary);
      const auto start = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(
          trainer->Train(points, persona.scores, DefaultStateConflicts(),
                         {.from_current_weights = true, .epochs = kEpochs}));
      retrains.push_back(std::chrono::duration<double>(
                             std::chrono::steady_clock::now() - start)
                             .count());
      std::unique_ptr<const ServedModel> candidate =
          *ServedModel::FromSnapshot(trainer->snapshot(), nullptr);
      const auto check_start = std::chrono::steady_clock::now();
      const std::vector<Datapoint> replay =
          *PromotionCheck::ReplayPoints(arrived, persona.vocabulary);
      benchmark::DoNotOptimize(PromotionCheck::Decide(
          *candidate, serving.get(), replay, persona.scores,
          PromotionCheck::kDefaultTolerance));
      checks.push_back(std::chrono::duration<double>(
                           std::chrono::steady_clock::now() - check_start)
                           .count());
      check_ratios.push_back(checks.back() / retrains.back());
      serving = std::move(candidate);
    }
  }
  std::sort(retrains.begin(), retrains.end());
  std::sort(checks.begin(), checks.end());
  std::sort(check_ratios.begin(), check_ratios.end());
  const auto scratch = *ModelTrainer::Create(ModelConfig::Default(),
                                             persona.vocabulary, embedder);
  const auto start = std::chrono::steady_clock::now();
  benchmark::DoNotOptimize(
      scratch->Train(persona.train_points, persona.scores));
  const double scratch_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  state.counters["retrains"] = retrains.size();
  state.counters["median_retrain_s"] = retrains[retrains.size() / 2];
  state.counters["p90_retrain_s"] = retrains[retrains.size() * 9 / 10];
  state.counters["max_retrain_s"] = retrains.back();
  state.counters["median_check_s"] = checks[checks.size() / 2];
  state.counters["max_check_s"] = checks.back();
  state.counters["median_check_per_retrain"] =
      check_ratios[check_ratios.size() / 2];
  state.counters["max_check_per_retrain"] = check_ratios.back();
  state.counters["scratch_40_tasks_s"] = scratch_seconds;
}
BENCHMARK(BM_WarmRetrainReplay)->Unit(benchmark::kSecond)->Iterations(1);

// A default-configuration personaA model after a few epochs: Predict costs
// the same whatever the weights.
std::unique_ptr<ModelTrainer> QuicklyTrained(const PersonaFixture& persona,
                                             const TextEmbedder& embedder) {
  ModelConfig config;
  config.max_epochs = 5;
  auto model = *ModelTrainer::Create(config, persona.vocabulary, embedder);
  (void)model->Train(persona.train_points, persona.scores);
  return model;
}

std::unique_ptr<const ServedModel> Served(const ModelTrainer& trainer) {
  return *ServedModel::FromSnapshot(trainer.snapshot(), nullptr);
}

// Mean time of `calls` predictions over the persona's test points, for
// comparisons inside one benchmark run.
double MicrosPerPredict(const ServedModel& model, const PersonaFixture& persona,
                        int calls) {
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < calls; ++i) {
    const Datapoint& point =
        persona.test_points[i % persona.test_points.size()];
    benchmark::DoNotOptimize(
        model.Predict(point.task, point.state, persona.scores, 3));
  }
  return std::chrono::duration<double, std::micro>(
             std::chrono::steady_clock::now() - start)
             .count() /
         calls;
}

void BM_PredictOneTask(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  const std::unique_ptr<ModelTrainer> trainer =
      QuicklyTrained(persona, embedder);
  const std::unique_ptr<const ServedModel> model = Served(*trainer);
  const ModelConfig& config = model->config();
  // Each test point's packed arithmetic, counted before the timed loop.
  std::vector<double> point_flops;
  std::vector<int> point_tokens;
  for (const Datapoint& point : persona.test_points) {
    auto sample = trainer->featurizer().Featurize(point.task, point.state,
                                                  persona.scores);
    if (!sample.ok()) {
      state.SkipWithError(sample.status().ToString().c_str());
      return;
    }
    std::vector<float> values;
    for (const nn::TokenSpec& token : sample->tokens) {
      if (token.kind != nn::TokenKind::kOut &&
          std::find(values.begin(), values.end(), token.value) == values.end())
        values.push_back(token.value);
    }
    const int task_tokens = static_cast<int>(sample->tokens.size());
    point_tokens.push_back(task_tokens);
    point_flops.push_back(PackedForwardFlops(config, task_tokens,
                                             static_cast<int>(values.size())));
  }
  size_t i = 0;
  int64_t tokens = 0;
  double flops = 0;
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    const size_t index = i++ % persona.test_points.size();
    const Datapoint& point = persona.test_points[index];
    auto prediction =
        model->Predict(point.task, point.state, persona.scores, 3);
    benchmark::DoNotOptimize(prediction);
    tokens += point_tokens[index];
    flops += point_flops[index];
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  state.counters["tokens_per_task"] =
      benchmark::Counter(double(tokens) / state.iterations());
  state.counters["MFLOP_per_prediction"] = flops / state.iterations() / 1e6;
  state.counters["GFLOPs"] = flops / seconds / 1e9;
  if (MeasuredPeakFlops() > 0) {
    state.counters["fraction_of_gemm_peak"] =
        flops / seconds / MeasuredPeakFlops();
  }
  // The same predictions through the float training network, in this run.
  constexpr int kReferenceCalls = 500;
  const auto reference_start = std::chrono::steady_clock::now();
  for (int c = 0; c < kReferenceCalls; ++c) {
    const Datapoint& point =
        persona.test_points[c % persona.test_points.size()];
    benchmark::DoNotOptimize(
        PredictWithFloatNetwork(trainer->snapshot(), trainer->featurizer(),
                                point.task, point.state, persona.scores, 3));
  }
  const double reference_us =
      std::chrono::duration<double, std::micro>(
          std::chrono::steady_clock::now() - reference_start)
          .count() /
      kReferenceCalls;
  state.counters["float_network_us"] = reference_us;
  state.counters["speedup_vs_float_network"] =
      reference_us / (seconds * 1e6 / state.iterations());
}
BENCHMARK(BM_PredictOneTask)->Unit(benchmark::kMicrosecond);

// A Predict whose concept scores were all estimated, as for a task in
// words nobody rated: the same positional Predict with every pair's
// uncertainty (so that the answer is discounted by how much rests on
// them) against without, alternating in this run; and what concept-scoring
// spends estimating one unseen action's scores (every concept of the type)
// from the dataset's ratings.
void BM_PredictOnEstimatedScores(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  const std::unique_ptr<const ServedModel> model =
      Served(*QuicklyTrained(persona, embedder));
  struct Inputs {
    std::vector<double> scores, uncertainty;
  };
  std::vector<Inputs> inputs;
  for (const Datapoint& point : persona.test_points) {
    Inputs& in = inputs.emplace_back();
    for (const ConceptPair& pair : model->RequiredScores(point.task)) {
      in.scores.push_back(
          *persona.scores.Find(pair.type, pair.item, pair.concept_text));
      in.uncertainty.push_back(1.0);
    }
  }
  const int kRounds = 200;
  double plain = 0, discounted = 0;
  for (auto _ : state) {
    for (int round = 0; round < 2 * kRounds; ++round) {
      const size_t i = round / 2 % inputs.size();
      const Datapoint& point = persona.test_points[i];
      const bool with = round % 2 == 1;
      const auto start = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(
          model->Predict(point.task, point.state, inputs[i].scores, 3,
                         with ? absl::Span<const double>(inputs[i].uncertainty)
                              : absl::Span<const double>()));
      (with ? discounted : plain) +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                        start)
              .count();
    }
  }
  const double calls = static_cast<double>(state.iterations()) * kRounds;
  state.counters["plain_us"] = plain / calls * 1e6;
  state.counters["discounted_us"] = discounted / calls * 1e6;
  state.counters["discounted_vs_plain"] = discounted / plain;

  TaacoDataset dataset(ResolveDataDir(""));
  absl::StatusOr<std::vector<RatedComponentScore>> ratings =
      dataset.LoadRatedScores();
  if (!ratings.ok()) {
    state.SkipWithError(ratings.status().ToString().c_str());
    return;
  }
  ScoreEstimator estimator;
  estimator.Build(*ratings);
  const std::vector<std::string>& concepts =
      persona.vocabulary.ConceptsOf(ComponentType::kAction);
  const int kEstimates = 50;
  const auto start = std::chrono::steady_clock::now();
  for (int e = 0; e < kEstimates; ++e) {
    const ScoreEstimator::Query query = estimator.Prepare(
        ComponentType::kAction, absl::StrCat("vacuuming bedroom ", e));
    for (const std::string& concept_text : concepts) {
      benchmark::DoNotOptimize(
          estimator.Estimate(query, NormalizeText(concept_text)));
    }
  }
  state.counters["estimate_unseen_action_us"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count() /
      kEstimates * 1e6;
}
BENCHMARK(BM_PredictOnEstimatedScores)->Unit(benchmark::kMillisecond);

// One hot model's Predict right after this thread slept for range(0)
// microseconds (its core idle, unless something else ran there), against
// back to back in this run: what a server thread pays on each wake-up at a
// modest request rate, beyond the wake-up itself.
void BM_PredictAfterIdle(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  const std::unique_ptr<const ServedModel> model =
      Served(*QuicklyTrained(persona, embedder));
  const auto idle = std::chrono::microseconds(state.range(0));
  size_t i = 0;
  for (auto _ : state) {
    std::this_thread::sleep_for(idle);
    const Datapoint& point =
        persona.test_points[i++ % persona.test_points.size()];
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(
        model->Predict(point.task, point.state, persona.scores, 3));
    state.SetIterationTime(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count());
  }
  state.counters["back_to_back_us"] = MicrosPerPredict(*model, persona, 2000);
}
BENCHMARK(BM_PredictAfterIdle)
    ->Arg(20)
    ->Arg(300)
    ->Arg(2000)
    ->UseManualTime()
    ->Unit(benchmark::kMicrosecond);

// What the personalization service does: 1,000 users' predict-only models
// resident, each Predict for another user (cold caches), against one model
// predicting over and over (hot), measured in this run.
// This process's resident memory, from /proc/self/statm.
double ResidentBytes() {
  std::ifstream statm("/proc/self/statm");
  double size_pages = 0, resident_pages = 0;
  statm >> size_pages >> resident_pages;
  return resident_pages * sysconf(_SC_PAGESIZE);
}

void BM_PredictServedModels(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  const std::string blob = QuicklyTrained(persona, embedder)->Serialize();
  constexpr int kUsers = 1000;
  std::vector<std::unique_ptr<const ServedModel>> models;
  const double resident_before = ResidentBytes();
  for (int u = 0; u < kUsers; ++u) {
    models.push_back(*ServedModel::Load(blob, nullptr));
  }
  // Measured on the first run only: later runs reuse the memory the first
  // one freed (the allocator keeps it).
  static const double resident_per_model =
      (ResidentBytes() - resident_before) / kUsers;
  int calls = 0;
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    const Datapoint& point =
        persona.test_points[calls % persona.test_points.size()];
    benchmark::DoNotOptimize(models[(calls * 7919) % kUsers]->Predict(
        point.task, point.state, persona.scores, 3));
    ++calls;
  }
  const double cold_us = std::chrono::duration<double, std::micro>(
                             std::chrono::steady_clock::now() - start)
                             .count() /
                         std::max(1, calls);
  const double hot_us = MicrosPerPredict(*models[0], persona, 2000);
  state.counters["users"] = kUsers;
  state.counters["resident_KB_per_model"] = resident_per_model / 1024;
  state.counters["stored_blob_KB"] = blob.size() / 1024.0;
  state.counters["one_hot_model_us"] = hot_us;
  state.counters["cold_over_hot"] = cold_us / hot_us;
}
BENCHMARK(BM_PredictServedModels)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  taaco::TuneAllocatorForTraining();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
