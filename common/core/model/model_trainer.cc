#include "common/core/model/model_trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/model/sample_batch.h"
#include "common/core/nn/adam_optimizer.h"
#include "common/util/status_macros.h"

namespace taaco {

struct ModelTrainer::Example {
  ModelSample sample;
  int label;
  std::vector<int> positions;
  bool has_explanation;
};

ModelTrainer::ModelTrainer(ModelSnapshot snapshot, const TextEmbedder* embedder)
    : snapshot_(std::move(snapshot)),
      featurizer_(snapshot_.config, snapshot_.vocabulary, embedder) {}

absl::StatusOr<std::unique_ptr<ModelTrainer>> ModelTrainer::Create(
    const ModelConfig& config, const Vocabulary& vocabulary,
    const TextEmbedder& embedder) {
  // Round-trip through Parse to validate ranges in one place.
  RETURN_IF_ERROR(ModelConfig::Parse(config.ToString()).status());
  ModelSnapshot snapshot;
  snapshot.config = config;
  snapshot.vocabulary = vocabulary;
  snapshot.embedder_name = embedder.name();
  const std::vector<std::string> texts = ConceptTokenTexts(vocabulary);
  ASSIGN_OR_RETURN(const std::vector<std::vector<float>> vectors,
                   embedder.Embed(texts));
  snapshot.concept_texts.setZero(static_cast<int>(texts.size()),
                                 embedder.dimension());
  for (size_t i = 0; i < vectors.size(); ++i) {
    if (static_cast<int>(vectors[i].size()) != embedder.dimension()) {
      return absl::InternalError("embedder returned a vector of wrong width");
    }
    for (int j = 0; j < embedder.dimension(); ++j) {
      snapshot.concept_texts(i, j) = vectors[i][j];
    }
  }
  nn::Rng rng(config.seed);
  snapshot.network.Init(
      ModelNetworkShape(config, vocabulary, embedder.dimension()), rng);
  return std::unique_ptr<ModelTrainer>(
      new ModelTrainer(std::move(snapshot), &embedder));
}

absl::StatusOr<std::unique_ptr<ModelTrainer>> ModelTrainer::FromBlob(
    const std::string& blob, const TextEmbedder* embedder) {
  ASSIGN_OR_RETURN(ModelSnapshot snapshot, DecodeModelSnapshot(blob));
  RETURN_IF_ERROR(CheckSameEmbedder(snapshot, embedder));
  for (nn::Param<float>* param : snapshot.network.Params()) {
    param->grad.setZero(param->value.rows(), param->value.cols());
  }
  return std::unique_ptr<ModelTrainer>(
      new ModelTrainer(std::move(snapshot), embedder));
}

nn::NetworkBatch<float> ModelTrainer::MakeBatch(
    const std::vector<const ModelSample*>& samples,
    nn::Matrix<float>& text_storage) const {
  return MakeSampleBatch(samples, 0, snapshot_.config.use_concepts,
                         snapshot_.network.shape().text_dim,
                         snapshot_.concept_texts, text_storage);
}

absl::StatusOr<std::vector<ModelTrainer::Example>> ModelTrainer::MakeExamples(
    const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
    TrainingReport& report) const {
  std::vector<Example> examples;
  examples.reserve(datapoints.size());
  for (const Datapoint& point : datapoints) {
    ASSIGN_OR_RETURN(ModelSample sample,
                     featurizer_.Featurize(point.task, point.state, scores));
    Example example{
        std::move(sample), static_cast<int>(point.label), {}, false};
    example.positions = featurizer_.ExplanationPositions(
        example.sample, point, report.unmatched_explanations);
    example.has_explanation = !example.positions.empty();
    examples.push_back(std::move(example));
  }
  return examples;
}

absl::StatusOr<std::unique_ptr<ModelTrainer>> ModelTrainer::FromPrior(
    const ModelSnapshot& prior, const ModelConfig& config,
    const Vocabulary& vocabulary, const TextEmbedder& embedder) {
  RETURN_IF_ERROR(CheckSameEmbedder(prior, &embedder));
  if (config.part_width != prior.config.part_width ||
      config.heads != prior.config.heads ||
      config.layers != prior.config.layers ||
      config.ff_width != prior.config.ff_width) {
    return absl::FailedPreconditionError(
        "the model configuration's network shape differs from the prior's");
  }
  ASSIGN_OR_RETURN(std::unique_ptr<ModelTrainer> trainer,
                   Create(config, vocabulary, embedder));
  nn::TaacoNetwork<float>& network = trainer->snapshot_.network;
  const nn::Param<float>* state_embedding =
      &network.embedding().state_embedding();
  const std::vector<const nn::Param<float>*> from = prior.network.Params();
  const std::vector<nn::Param<float>*> to = network.Params();
  for (size_t i = 0; i < to.size(); ++i) {
    if (to[i] != state_embedding) {
      to[i]->value = from[i]->value;
      continue;
    }
    for (size_t j = 0; j < vocabulary.state_variables.size(); ++j) {
      const int k = prior.vocabulary.StateIndex(vocabulary.state_variables[j]);
      if (k >= 0) to[i]->value.row(j) = from[i]->value.row(k);
    }
  }
  if (config.prior_anchor > 0) {
    for (const nn::Param<float>* param : to) {
      trainer->prior_weights_.push_back(param->value);
    }
  }
  return trainer;
}

absl::StatusOr<TrainingReport> ModelTrainer::Train(
    const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
    const std::vector<StateConflict>& conflicts,
    const TrainingSchedule& schedule) {
  const auto start = std::chrono::steady_clock::now();
  const ModelConfig& config = snapshot_.config;
  nn::TaacoNetwork<float>& network = snapshot_.network;
  TrainingReport report;
  report.datapoints = static_cast<int>(datapoints.size());
  if (datapoints.empty()) {
    return absl::InvalidArgumentError("no training datapoints");
  }
  ASSIGN_OR_RETURN(const std::vector<Example> examples,
                   MakeExamples(datapoints, scores, report));

  // From scratch, training starts from the configured seed; a warm start
  // draws its dropout and augmentation from a seed of its own.
  nn::Rng rng(schedule.from_current_weights
                  ? config.seed + 7919 * datapoints.size()
                  : config.seed);
  // A warm start keeps Adam's moments: started afresh on a converged
  // network, Adam scales its tiny gradients up to full-size steps and
  // throws the fit away.
  if (!schedule.from_current_weights || optimizer_ == nullptr) {
    if (!schedule.from_current_weights) network.Init(network.shape(), rng);
    optimizer_ = std::make_unique<nn::AdamOptimizer<float>>(
        network.Params(), config.learning_rate);
  }
  nn::AdamOptimizer<float>& optimizer = *optimizer_;
  optimizer.set_learning_rate(config.learning_rate);
  // The first training from a prior's weights stays near them.
  const bool anchored = schedule.from_current_weights &&
                        config.prior_anchor > 0 && !prior_weights_.empty();
  if (anchored) {
    // The same pull per epoch whatever the number of steps in it: as
    // a prior weighs against the sum of the data's evidence, its share of
    // each step falls with the data.
    const int steps_per_epoch = static_cast<int>(
        (examples.size() + config.batch_size - 1) / config.batch_size);
    optimizer.set_anchor(std::move(prior_weights_),
                         config.prior_anchor / steps_per_epoch);
  }
  prior_weights_.clear();
  const int max_epochs =
      schedule.epochs > 0 ? schedule.epochs : config.max_epochs;
  std::vector<int> order(examples.size());
  std::iota(order.begin(), order.end(), 0);
  std::bernoulli_distribution augment(config.state_augmentation);
  std::vector<ModelSample> batch_samples;
  nn::Matrix<float> text_storage;
  double best_loss = 1e300;
  int epochs_since_best = 0;
  for (int epoch = 0; epoch < max_epochs; ++epoch) {
    if (config.cosine_decay) {
      optimizer.set_learning_rate(config.learning_rate * 0.5 *
                                  (1 + std::cos(M_PI * epoch / max_epochs)));
    }
    std::shuffle(order.begin(), order.end(), rng);
    double epoch_loss = 0, epoch_classification = 0;
    for (size_t begin = 0; begin < order.size(); begin += config.batch_size) {
      const size_t end = std::min(order.size(), begin + config.batch_size);
      batch_samples.clear();
      for (size_t i = begin; i < end; ++i) {
        batch_samples.push_back(examples[order[i]].sample);
        if (config.state_augmentation > 0 && augment(rng)) {
          // Unknown facts become random known ones; the label stands
          // because the task's preferences do not depend on them.
          std::vector<StateValue> state = datapoints[order[i]].state;
          CompleteStateUniformly(state, snapshot_.vocabulary, conflicts, rng);
          ModelSample& sample = batch_samples.back();
          for (size_t j = 0; j < state.size(); ++j) {
            sample.tokens[sample.first_state_token + j].value =
                featurizer_.StateTokenValue(state[j]);
          }
        }
      }
      std::vector<const ModelSample*> pointers;
      for (const ModelSample& sample : batch_samples) {
        pointers.push_back(&sample);
      }
      nn::NetworkBatch<float> batch = MakeBatch(pointers, text_storage);
      for (size_t i = begin; i < end; ++i) {
        const Example& example = examples[order[i]];
        batch.labels[i - begin] = example.label;
        batch.explanation_positions[i - begin] = example.positions;
        batch.has_explanation[i - begin] = example.has_explanation;
      }
      const nn::LossBreakdown loss = network.ForwardBackward(
          batch, config.explanation_weight, config.dropout, &rng);
      optimizer.Step();
      epoch_loss += loss.total * (end - begin);
      epoch_classification += loss.classification * (end - begin);
    }
    epoch_loss /= examples.size();
    report.epochs = epoch + 1;
    report.final_loss = epoch_loss;
    report.final_classification_loss = epoch_classification / examples.size();
    if (config.early_stop_patience > 0) {
      if (epoch_loss < best_loss * 0.99) {
        best_loss = epoch_loss;
        epochs_since_best = 0;
      } else if (++epochs_since_best >= config.early_stop_patience) {
        break;
      }
    }
  }
  if (anchored) optimizer.set_anchor({}, 0);
  report.train_accuracy = TrainAccuracy(examples);
  report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return report;
}

double ModelTrainer::TrainAccuracy(const std::vector<Example>& examples) const {
  nn::Matrix<float> text_storage;
  int correct = 0;
  for (const Example& example : examples) {
    nn::NetworkBatch<float> batch = MakeBatch({&example.sample}, text_storage);
    nn::TaacoNetwork<float>::Output output;
    snapshot_.network.Forward(batch, 0.0, nullptr, output);
    Eigen::Index argmax;
    output.logits.row(0).maxCoeff(&argmax);
    if (argmax == example.label) ++correct;
  }
  return double(correct) / examples.size();
}

}  // namespace taaco
