#include "common/core/taaco_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numeric>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/core/adam_optimizer.h"
#include "common/core/datapoint_expansion.h"
#include "common/core/model_blob.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

absl::string_view Article(ComponentType type) {
  return type == ComponentType::kAction || type == ComponentType::kActivity ||
                 type == ComponentType::kObject
             ? "an"
             : "a";
}

}  // namespace

std::string ExplanationSentence(const ConceptPair& pair) {
  const absl::string_view type_name = ComponentTypeName(pair.type);
  if (pair.concept_text.empty()) {
    return absl::StrCat(pair.item, " (", type_name, ")");
  }
  // Concepts are relative clauses ("can easily hurt ...") or already start
  // with "that" ("that a user might want ...").
  const bool has_that = absl::StartsWith(pair.concept_text, "that ");
  return absl::StrCat(pair.item, " is ", Article(pair.type), " ", type_name,
                      has_that ? " " : " that ", pair.concept_text);
}

absl::StatusOr<std::unique_ptr<TaacoModel>> TaacoModel::Create(
    const ModelConfig& config, const Vocabulary& vocabulary,
    const TextEmbedder& embedder) {
  // Round-trip through Parse to validate ranges in one place.
  absl::StatusOr<ModelConfig> checked = ModelConfig::Parse(config.ToString());
  if (!checked.ok()) return checked.status();
  std::unique_ptr<TaacoModel> model(new TaacoModel());
  model->config_ = config;
  model->vocabulary_ = vocabulary;
  model->embedder_ = &embedder;
  model->embedder_name_ = embedder.name();
  if (absl::Status status = model->InitTextTable(embedder); !status.ok()) {
    return status;
  }
  nn::NetworkShape shape;
  shape.text_dim = embedder.dimension();
  shape.num_states = static_cast<int>(vocabulary.state_variables.size());
  shape.part_width = config.part_width;
  shape.heads = config.heads;
  shape.layers = config.layers;
  shape.ff_width = config.ff_width;
  nn::Rng rng(config.seed);
  model->network_.Init(shape, rng);
  model->PrepareForPrediction();
  return model;
}

absl::Status TaacoModel::InitTextTable(const TextEmbedder& embedder) {
  std::vector<std::string> texts;
  for (ComponentType type : kAllComponentTypes) {
    concept_row_offset_[static_cast<int>(type)] =
        static_cast<int>(texts.size());
    for (const std::string& text : vocabulary_.ConceptsOf(type)) {
      texts.push_back(text);
    }
  }
  absl::StatusOr<std::vector<std::vector<float>>> vectors =
      embedder.Embed(texts);
  if (!vectors.ok()) return vectors.status();
  concept_texts_.setZero(static_cast<int>(texts.size()), embedder.dimension());
  for (size_t i = 0; i < vectors->size(); ++i) {
    if (static_cast<int>((*vectors)[i].size()) != embedder.dimension()) {
      return absl::InternalError("embedder returned a vector of wrong width");
    }
    for (int j = 0; j < embedder.dimension(); ++j) {
      concept_texts_(i, j) = (*vectors)[i][j];
    }
  }
  return absl::OkStatus();
}

void TaacoModel::PrepareForPrediction() {
  if (concept_texts_.rows() > 0)
    network_.ProjectTexts(concept_texts_, projected_concepts_);
  inference_ = std::make_unique<nn::InferenceNetwork>(
      network_, config_.use_concepts ? &projected_concepts_ : nullptr,
      *kernels_);
}

std::vector<ConceptPair> TaacoModel::RequiredScores(const Task& task) const {
  std::vector<ConceptPair> out;
  if (!config_.use_concepts) return out;
  for (ComponentType type : kAllComponentTypes) {
    for (const std::string& item : task.Items(type)) {
      for (const std::string& concept_text : vocabulary_.ConceptsOf(type)) {
        out.push_back({type, item, concept_text});
      }
    }
  }
  return out;
}

absl::StatusOr<TaacoModel::Sample> TaacoModel::Featurize(
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores) const {
  return FeaturizeWith(
      task, state,
      [&](int /*pair_index*/, ComponentType type, const std::string& item,
          const std::string& text) { return scores.Find(type, item, text); });
}

absl::StatusOr<TaacoModel::Sample> TaacoModel::FeaturizeWith(
    const Task& task, const std::vector<StateValue>& state,
    ScoreLookup scores) const {
  const size_t num_states = vocabulary_.state_variables.size();
  if (state.size() != num_states) {
    return absl::InvalidArgumentError(
        absl::StrCat("state has ", state.size(), " values; the vocabulary has ",
                     num_states, " state variables"));
  }
  Sample sample;
  const size_t num_tokens =
      1 + (config_.use_concepts ? CountPairs(task) : CountItems(task)) +
      num_states;
  sample.tokens.reserve(num_tokens);
  sample.origins.reserve(num_tokens);
  sample.tokens.push_back({nn::TokenKind::kOut, 0, 0, 0, 0});
  sample.origins.push_back({});
  if (config_.use_concepts) {
    int pair_index = 0;  // RequiredScores' order
    for (ComponentType type : kAllComponentTypes) {
      const auto& concepts = vocabulary_.ConceptsOf(type);
      const absl::Span<const std::string> items = task.Items(type);
      for (size_t i = 0; i < items.size(); ++i) {
        const std::string& item = items[i];
        for (size_t c = 0; c < concepts.size(); ++c) {
          std::optional<double> score =
              scores(pair_index++, type, item, concepts[c]);
          if (!score.has_value()) {
            return absl::NotFoundError(
                absl::StrCat("no concept score for (", ComponentTypeName(type),
                             " \"", item, "\", \"", concepts[c], "\")"));
          }
          sample.tokens.push_back({nn::TokenKind::kConcept,
                                   static_cast<int>(type),
                                   ConceptRow(type, static_cast<int>(c)), 0,
                                   static_cast<float>(*score)});
          sample.origins.push_back({nn::TokenKind::kConcept, type,
                                    static_cast<int>(i), static_cast<int>(c),
                                    -1});
        }
      }
    }
  } else {
    if (embedder_ == nullptr) {
      return absl::FailedPreconditionError(
          "a no-concepts model needs a text embedder to embed item texts");
    }
    std::vector<std::string> texts;
    for (ComponentType type : kAllComponentTypes) {
      const absl::Span<const std::string> items = task.Items(type);
      for (size_t i = 0; i < items.size(); ++i) {
        sample.tokens.push_back({nn::TokenKind::kConcept,
                                 static_cast<int>(type),
                                 static_cast<int>(texts.size()), 0, 1.0f});
        sample.origins.push_back(
            {nn::TokenKind::kConcept, type, static_cast<int>(i), -1, -1});
        texts.push_back(items[i]);
      }
    }
    absl::StatusOr<std::vector<std::vector<float>>> vectors =
        embedder_->Embed(texts);
    if (!vectors.ok()) return vectors.status();
    sample.own_texts.resize(static_cast<int>(texts.size()),
                            embedder_->dimension());
    for (size_t i = 0; i < vectors->size(); ++i) {
      for (int j = 0; j < embedder_->dimension(); ++j) {
        sample.own_texts(i, j) = (*vectors)[i][j];
      }
    }
  }
  sample.first_state_token = static_cast<int>(sample.tokens.size());
  for (size_t j = 0; j < num_states; ++j) {
    sample.tokens.push_back({nn::TokenKind::kState, nn::kStateTypeSlot, 0,
                             static_cast<int>(j), StateTokenValue(state[j])});
    sample.origins.push_back({nn::TokenKind::kState, ComponentType::kAction, -1,
                              -1, static_cast<int>(j)});
  }
  return sample;
}

nn::NetworkBatch<float> TaacoModel::MakeBatch(
    const std::vector<const Sample*>& samples, int pad_to,
    nn::Matrix<float>& text_storage) const {
  nn::NetworkBatch<float> batch;
  int rows = 0;
  int own_rows = 0;
  for (const Sample* sample : samples) {
    rows += std::max(static_cast<int>(sample->tokens.size()), pad_to);
    own_rows += static_cast<int>(sample->own_texts.rows());
  }
  batch.tokens.reserve(rows);
  batch.layout.num_rows = rows;
  const bool own_texts = !config_.use_concepts;
  if (own_texts) text_storage.resize(own_rows, network_.shape().text_dim);
  int own_offset = 0;
  for (const Sample* sample : samples) {
    batch.layout.offsets.push_back(static_cast<int>(batch.tokens.size()));
    batch.layout.lengths.push_back(static_cast<int>(sample->tokens.size()));
    for (nn::TokenSpec token : sample->tokens) {
      if (own_texts && token.kind == nn::TokenKind::kConcept) {
        token.text_row += own_offset;
      }
      batch.tokens.push_back(token);
    }
    for (int pad = static_cast<int>(sample->tokens.size()); pad < pad_to;
         ++pad) {
      batch.tokens.push_back({});
    }
    if (own_texts && sample->own_texts.rows() > 0) {
      text_storage.middleRows(own_offset, sample->own_texts.rows()) =
          sample->own_texts;
      own_offset += static_cast<int>(sample->own_texts.rows());
    }
  }
  batch.text_embeddings = own_texts ? &text_storage : &concept_texts_;
  batch.labels.assign(samples.size(), -1);
  batch.explanation_positions.resize(samples.size());
  batch.has_explanation.assign(samples.size(), 0);
  return batch;
}

std::vector<int> TaacoModel::ExplanationPositions(const Sample& sample,
                                                  const Datapoint& datapoint,
                                                  int& unmatched) const {
  std::vector<int> positions;
  for (const ConceptPair& pair : datapoint.explanations) {
    const std::string item = NormalizeText(pair.item);
    const int concept_index =
        config_.use_concepts
            ? vocabulary_.ConceptIndex(pair.type, pair.concept_text)
            : -1;
    bool matched = false;
    for (size_t i = 1; i < sample.origins.size(); ++i) {
      const TokenOrigin& origin = sample.origins[i];
      if (origin.kind == nn::TokenKind::kConcept && origin.type == pair.type &&
          origin.concept_index == concept_index &&
          NormalizeText(datapoint.task.Items(origin.type)[origin.item_index]) ==
              item) {
        positions.push_back(static_cast<int>(i));
        matched = true;
      }
    }
    if (!matched) ++unmatched;
  }
  if (datapoint.trigger_state >= 0) {
    positions.push_back(sample.first_state_token + datapoint.trigger_state);
  }
  std::sort(positions.begin(), positions.end());
  positions.erase(std::unique(positions.begin(), positions.end()),
                  positions.end());
  return positions;
}

absl::StatusOr<TrainingReport> TaacoModel::Train(
    const std::vector<Datapoint>& datapoints, const ConceptScoreTable& scores,
    const std::vector<StateConflict>& conflicts) {
  if (predict_only_) {
    return absl::FailedPreconditionError(
        "a model loaded for prediction only cannot be trained");
  }
  const auto start = std::chrono::steady_clock::now();
  TrainingReport report;
  report.datapoints = static_cast<int>(datapoints.size());
  if (datapoints.empty()) {
    return absl::InvalidArgumentError("no training datapoints");
  }
  struct Example {
    Sample sample;
    int label;
    std::vector<int> positions;
    bool has_explanation;
  };
  std::vector<Example> examples;
  examples.reserve(datapoints.size());
  for (const Datapoint& point : datapoints) {
    absl::StatusOr<Sample> sample = Featurize(point.task, point.state, scores);
    if (!sample.ok()) return sample.status();
    Example example{*std::move(sample),
                    static_cast<int>(point.label),
                    {},
                    point.HasExplanation()};
    example.positions = ExplanationPositions(example.sample, point,
                                             report.unmatched_explanations);
    example.has_explanation = !example.positions.empty();
    examples.push_back(std::move(example));
  }

  // Fresh weights: training always starts from the configured seed.
  nn::Rng rng(config_.seed);
  network_.Init(network_.shape(), rng);
  nn::AdamOptimizer<float> optimizer(network_.Params(), config_.learning_rate);
  std::vector<int> order(examples.size());
  std::iota(order.begin(), order.end(), 0);
  std::bernoulli_distribution augment(config_.state_augmentation);
  std::vector<Sample> batch_samples;
  nn::Matrix<float> text_storage;
  double best_loss = 1e300;
  int epochs_since_best = 0;
  for (int epoch = 0; epoch < config_.max_epochs; ++epoch) {
    if (config_.cosine_decay) {
      optimizer.set_learning_rate(
          config_.learning_rate * 0.5 *
          (1 + std::cos(M_PI * epoch / config_.max_epochs)));
    }
    std::shuffle(order.begin(), order.end(), rng);
    double epoch_loss = 0, epoch_classification = 0;
    for (size_t begin = 0; begin < order.size(); begin += config_.batch_size) {
      const size_t end = std::min(order.size(), begin + config_.batch_size);
      batch_samples.clear();
      for (size_t i = begin; i < end; ++i) {
        const Example& example = examples[order[i]];
        batch_samples.push_back(example.sample);
        if (config_.state_augmentation > 0 && augment(rng)) {
          // Unknown facts become random known ones; the label stands
          // because the task's preferences do not depend on them.
          std::vector<StateValue> state = datapoints[order[i]].state;
          CompleteStateUniformly(state, vocabulary_, conflicts, rng);
          Sample& sample = batch_samples.back();
          for (size_t j = 0; j < state.size(); ++j) {
            sample.tokens[sample.first_state_token + j].value =
                StateTokenValue(state[j]);
          }
        }
      }
      std::vector<const Sample*> pointers;
      for (const Sample& sample : batch_samples) pointers.push_back(&sample);
      nn::NetworkBatch<float> batch = MakeBatch(pointers, 0, text_storage);
      for (size_t i = begin; i < end; ++i) {
        const Example& example = examples[order[i]];
        batch.labels[i - begin] = example.label;
        batch.explanation_positions[i - begin] = example.positions;
        batch.has_explanation[i - begin] = example.has_explanation;
      }
      const nn::LossBreakdown loss = network_.ForwardBackward(
          batch, config_.explanation_weight, config_.dropout, &rng);
      optimizer.Step();
      epoch_loss += loss.total * (end - begin);
      epoch_classification += loss.classification * (end - begin);
    }
    epoch_loss /= examples.size();
    report.epochs = epoch + 1;
    report.final_loss = epoch_loss;
    report.final_classification_loss = epoch_classification / examples.size();
    if (config_.early_stop_patience > 0) {
      if (epoch_loss < best_loss * 0.99) {
        best_loss = epoch_loss;
        epochs_since_best = 0;
      } else if (++epochs_since_best >= config_.early_stop_patience) {
        break;
      }
    }
  }

  int correct = 0;
  for (const Example& example : examples) {
    nn::NetworkBatch<float> batch =
        MakeBatch({&example.sample}, 0, text_storage);
    nn::TaacoNetwork<float>::Output output;
    network_.Forward(batch, 0.0, nullptr, output);
    Eigen::Index argmax;
    output.logits.row(0).maxCoeff(&argmax);
    if (argmax == example.label) ++correct;
  }
  report.train_accuracy = double(correct) / examples.size();
  PrepareForPrediction();
  report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return report;
}

absl::StatusOr<Prediction> TaacoModel::Predict(
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores, int num_explanations) const {
  absl::StatusOr<Sample> sample = Featurize(task, state, scores);
  if (!sample.ok()) return sample.status();
  return PredictSample(*sample, task, state, num_explanations);
}

absl::StatusOr<Prediction> TaacoModel::Predict(
    const Task& task, const std::vector<StateValue>& state,
    const std::vector<double>& pair_scores, int num_explanations) const {
  const size_t expected = config_.use_concepts ? CountPairs(task) : 0;
  if (pair_scores.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat(pair_scores.size(), " pair scores for a task with ",
                     expected, " concept pairs"));
  }
  absl::StatusOr<Sample> sample =
      FeaturizeWith(task, state,
                    [&](int pair_index, ComponentType, const std::string&,
                        const std::string&) -> std::optional<double> {
                      return pair_scores[pair_index];
                    });
  if (!sample.ok()) return sample.status();
  return PredictSample(*sample, task, state, num_explanations);
}

size_t TaacoModel::CountItems(const Task& task) {
  size_t count = 0;
  for (ComponentType type : kAllComponentTypes) {
    count += task.Items(type).size();
  }
  return count;
}

size_t TaacoModel::CountPairs(const Task& task) const {
  size_t count = 0;
  for (ComponentType type : kAllComponentTypes) {
    count += task.Items(type).size() * vocabulary_.ConceptsOf(type).size();
  }
  return count;
}

absl::StatusOr<Prediction> TaacoModel::PredictSample(
    const Sample& sample, const Task& task,
    const std::vector<StateValue>& state, int num_explanations) const {
  nn::InferenceNetwork::Output output;
  if (inference_ != nullptr) {
    if (config_.use_concepts) {
      inference_->Forward(sample.tokens, output);
    } else {
      nn::Matrix<float> projected;  // the items' own texts
      network_.ProjectTexts(sample.own_texts, projected);
      inference_->Forward(sample.tokens, projected, output);
    }
  } else {
    nn::Matrix<float> text_storage;
    nn::NetworkBatch<float> batch = MakeBatch({&sample}, 0, text_storage);
    if (config_.use_concepts && projected_concepts_.rows() > 0) {
      batch.projected_texts = &projected_concepts_;
    }
    // The training network itself, in float (after network() handed out
    // mutable weights, the packed copy may be stale).
    nn::TaacoNetwork<float>::Output reference;
    network_.Forward(batch, 0.0, nullptr, reference);
    for (int c = 0; c < kNumAdaptations; ++c) {
      output.logits[c] = reference.logits(0, c);
    }
    const nn::RowVector<float>& attention = reference.out_attention[0];
    output.out_attention.assign(attention.data(),
                                attention.data() + attention.size());
  }

  Prediction prediction;
  const auto& logits = output.logits;
  const float max_logit = *std::max_element(logits.begin(), logits.end());
  double sum = 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    prediction.probabilities[c] = std::exp(double(logits[c] - max_logit));
    sum += prediction.probabilities[c];
  }
  int best = 0;
  for (int c = 0; c < kNumAdaptations; ++c) {
    prediction.probabilities[c] /= sum;
    if (prediction.probabilities[c] > prediction.probabilities[best]) best = c;
  }
  prediction.adaptation = static_cast<Adaptation>(best);

  const std::vector<float>& attention = output.out_attention;
  // A fact that does not hold explains nothing ("because the user is
  // asleep" while they are awake), so only true state facts compete.
  std::vector<int> candidates;
  candidates.reserve(sample.tokens.size());
  for (int t = 1; t < static_cast<int>(sample.tokens.size()); ++t) {
    const TokenOrigin& origin = sample.origins[t];
    if (origin.kind == nn::TokenKind::kState &&
        state[origin.state_index] != StateValue::kTrue) {
      continue;
    }
    candidates.push_back(t);
  }
  const int k =
      std::clamp(num_explanations, 0, static_cast<int>(candidates.size()));
  std::partial_sort(candidates.begin(), candidates.begin() + k,
                    candidates.end(), [&](int a, int b) {
                      return attention[a] > attention[b] ||
                             (attention[a] == attention[b] && a < b);
                    });
  for (int i = 0; i < k; ++i) {
    const TokenOrigin& origin = sample.origins[candidates[i]];
    ExplanationItem item;
    item.probability =
        nn::ExplanationProbability(double(attention[candidates[i]]));
    if (origin.kind == nn::TokenKind::kState) {
      item.is_state = true;
      item.state_variable = vocabulary_.state_variables[origin.state_index];
      item.sentence = item.state_variable;
    } else {
      item.pair.type = origin.type;
      item.pair.item = task.Items(origin.type)[origin.item_index];
      if (origin.concept_index >= 0) {
        item.pair.concept_text =
            vocabulary_.ConceptsOf(origin.type)[origin.concept_index];
      }
      item.sentence = ExplanationSentence(item.pair);
    }
    prediction.explanations.push_back(std::move(item));
  }
  return prediction;
}

absl::StatusOr<std::string> TaacoModel::Serialize() const {
  if (predict_only_) {
    return absl::FailedPreconditionError(
        "a model loaded for prediction only has no float weights to save");
  }
  ModelBlobWriter writer;
  writer.PutString(config_.ToString());
  for (ComponentType type : kAllComponentTypes) {
    writer.PutStringList(vocabulary_.ConceptsOf(type));
  }
  writer.PutStringList(vocabulary_.state_variables);
  writer.PutString(embedder_name_);
  writer.PutMatrix("concept_texts", concept_texts_);
  const auto params = network_.Params();
  writer.PutU64(params.size());
  for (const nn::Param<float>* param : params) {
    writer.PutMatrix(param->name, param->value);
  }
  return writer.Finish();
}

absl::StatusOr<std::unique_ptr<TaacoModel>> TaacoModel::Deserialize(
    const std::string& bytes, const TextEmbedder* embedder, ModelUse use,
    const kernels::Kernels& kernels) {
  absl::StatusOr<ModelBlobReader> reader = ModelBlobReader::Open(bytes);
  if (!reader.ok()) return reader.status();
  std::unique_ptr<TaacoModel> model(new TaacoModel());
  model->kernels_ = &kernels;
  absl::StatusOr<std::string> config_text = reader->GetString();
  if (!config_text.ok()) return config_text.status();
  // Blobs written before state_true_only existed were trained on signed
  // state values; the written keys override this.
  absl::StatusOr<ModelConfig> config =
      ModelConfig::Parse("state_true_only=0 " + *config_text);
  if (!config.ok()) return config.status();
  model->config_ = *config;
  for (ComponentType type : kAllComponentTypes) {
    absl::StatusOr<std::vector<std::string>> list = reader->GetStringList();
    if (!list.ok()) return list.status();
    model->vocabulary_.concepts[static_cast<int>(type)] = *std::move(list);
  }
  absl::StatusOr<std::vector<std::string>> states = reader->GetStringList();
  if (!states.ok()) return states.status();
  model->vocabulary_.state_variables = *std::move(states);
  absl::StatusOr<std::string> embedder_name = reader->GetString();
  if (!embedder_name.ok()) return embedder_name.status();
  model->embedder_name_ = *embedder_name;
  if (embedder != nullptr) {
    if (embedder->name() != model->embedder_name_) {
      return absl::FailedPreconditionError(
          absl::StrCat("model was trained with embedder ",
                       model->embedder_name_, ", not ", embedder->name()));
    }
    model->embedder_ = embedder;
  }
  if (absl::Status status =
          reader->GetMatrix("concept_texts", model->concept_texts_);
      !status.ok()) {
    return status;
  }
  int offset = 0;
  for (ComponentType type : kAllComponentTypes) {
    model->concept_row_offset_[static_cast<int>(type)] = offset;
    offset += static_cast<int>(model->vocabulary_.ConceptsOf(type).size());
  }
  if (offset != model->concept_texts_.rows()) {
    return absl::DataLossError(
        "model blob: concept table does not match vocabulary");
  }
  nn::NetworkShape shape;
  shape.text_dim = static_cast<int>(model->concept_texts_.cols());
  shape.num_states =
      static_cast<int>(model->vocabulary_.state_variables.size());
  shape.part_width = config->part_width;
  shape.heads = config->heads;
  shape.layers = config->layers;
  shape.ff_width = config->ff_width;
  nn::Rng rng(0);
  model->network_.Init(shape, rng);
  const auto params = model->network_.Params();
  absl::StatusOr<uint64_t> count = reader->GetU64();
  if (!count.ok()) return count.status();
  if (*count != params.size()) {
    return absl::DataLossError("model blob: wrong number of tensors");
  }
  for (nn::Param<float>* param : params) {
    const Eigen::Index rows = param->value.rows(), cols = param->value.cols();
    if (absl::Status status = reader->GetMatrix(param->name, param->value);
        !status.ok()) {
      return status;
    }
    if (param->value.rows() != rows || param->value.cols() != cols) {
      return absl::DataLossError(
          absl::StrCat("model blob: tensor ", param->name, " has wrong shape"));
    }
    // A loaded model serves predictions: no gradient buffers (half its
    // memory). Train and network() allocate them again.
    param->grad.resize(0, 0);
  }
  if (!reader->AtEnd()) {
    return absl::DataLossError("model blob: trailing bytes");
  }
  model->PrepareForPrediction();
  if (use == ModelUse::kPredictOnly) model->ReleaseTrainingState();
  return model;
}

void TaacoModel::ReleaseTrainingState() {
  predict_only_ = true;
  // Predict reads the packed encoder and the projected concept texts; the
  // projection itself is still needed where items bring their own texts.
  for (nn::Param<float>* param : network_.Params()) {
    const bool projection =
        absl::StartsWith(param->name, "embedding.concept_projector");
    if (absl::StartsWith(param->name, "encoder.") ||
        absl::StartsWith(param->name, "head.") ||
        (projection && config_.use_concepts)) {
      nn::Matrix<float>().swap(param->value);
      nn::Matrix<float>().swap(param->grad);
    }
  }
  if (config_.use_concepts) {
    // The packed network keeps its own copy of the projected texts.
    nn::Matrix<float>().swap(concept_texts_);
    nn::Matrix<float>().swap(projected_concepts_);
  }
}

}  // namespace taaco
