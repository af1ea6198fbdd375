// Training and inference speed of the core model on personaA's data.
#include "benchmark/benchmark.h"
#include "common/core/datapoint_expansion.h"
#include "common/core/dataset_loader.h"
#include "common/core/hashed_ngram_embedder.h"
#include "common/core/taaco_model.h"
#include "common/util/allocator_tuning.h"
#include "common/util/data_dir.h"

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
    std::vector<TaskFeedback> train(f->feedback.begin(), f->feedback.begin() + 40);
    std::vector<TaskFeedback> test(f->feedback.begin() + 40, f->feedback.end());
    f->train_points = *ExpandForTraining(train, f->vocabulary);
    f->test_points = *ExpandForTesting(test, f->vocabulary, DefaultStateConflicts(), 1);
    return f;
  }();
  return *fixture;
}

void BM_TrainFortyTasks(benchmark::State& state, bool paper) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  ModelConfig config = paper ? ModelConfig::Paper() : ModelConfig::Default();
  double accuracy = 0;
  for (auto _ : state) {
    auto model = TaacoModel::Create(config, persona.vocabulary, embedder);
    auto report = (*model)->Train(persona.train_points, persona.scores);
    accuracy = report->train_accuracy;
    state.counters["epochs"] = report->epochs;
  }
  state.counters["datapoints"] = persona.train_points.size();
  state.counters["train_accuracy"] = accuracy;
}
BENCHMARK_CAPTURE(BM_TrainFortyTasks, default_config, false)
    ->Unit(benchmark::kSecond)->Iterations(3);
BENCHMARK_CAPTURE(BM_TrainFortyTasks, paper_config, true)
    ->Unit(benchmark::kSecond)->Iterations(1);

void BM_PredictOneTask(benchmark::State& state) {
  const PersonaFixture& persona = PersonaA();
  const HashedNgramEmbedder embedder;
  ModelConfig config;
  config.max_epochs = 5;
  auto model = *TaacoModel::Create(config, persona.vocabulary, embedder);
  (void)model->Train(persona.train_points, persona.scores);
  size_t i = 0;
  int64_t tokens = 0;
  for (auto _ : state) {
    const Datapoint& point = persona.test_points[i++ % persona.test_points.size()];
    auto prediction = model->Predict(point.task, point.state, persona.scores, 3);
    benchmark::DoNotOptimize(prediction);
    tokens += static_cast<int64_t>(model->RequiredScores(point.task).size()) +
              1 + static_cast<int64_t>(persona.vocabulary.state_variables.size());
  }
  state.counters["tokens_per_task"] =
      benchmark::Counter(double(tokens) / state.iterations());
}
BENCHMARK(BM_PredictOneTask)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  taaco::TuneAllocatorForTraining();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
