#include "common/core/model/model_featurizer.h"

#include <algorithm>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "common/util/text_normalization.h"

namespace taaco {

ModelFeaturizer::ModelFeaturizer(const ModelConfig& config,
                                 const Vocabulary& vocabulary,
                                 const TextEmbedder* item_embedder)
    : config_(config), vocabulary_(vocabulary), item_embedder_(item_embedder) {
  int offset = 0;
  for (ComponentType type : kAllComponentTypes) {
    concept_row_offset_[static_cast<int>(type)] = offset;
    offset += static_cast<int>(vocabulary_.ConceptsOf(type).size());
  }
}

std::vector<std::string> ConceptTokenTexts(const Vocabulary& vocabulary) {
  std::vector<std::string> texts;
  for (ComponentType type : kAllComponentTypes) {
    for (const std::string& text : vocabulary.ConceptsOf(type)) {
      texts.push_back(text);
    }
  }
  return texts;
}

std::vector<ConceptPair> ModelFeaturizer::RequiredScores(
    const Task& task) const {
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

std::vector<ConceptPair> ModelFeaturizer::RequiredScores(
    const std::vector<TaskFeedback>& feedback) const {
  std::vector<ConceptPair> out;
  absl::flat_hash_set<std::string> seen;
  for (const TaskFeedback& task : feedback) {
    for (ConceptPair& pair : RequiredScores(task.task)) {
      if (seen.insert(ConceptScoreTable::Key(pair.type, pair.item,
                                             pair.concept_text))
              .second) {
        out.push_back(std::move(pair));
      }
    }
  }
  return out;
}

absl::StatusOr<ModelSample> ModelFeaturizer::Featurize(
    const Task& task, const std::vector<StateValue>& state,
    const ConceptScoreTable& scores) const {
  return FeaturizeWith(
      task, state,
      [&](int /*pair_index*/, ComponentType type, const std::string& item,
          const std::string& text) { return scores.Find(type, item, text); });
}

absl::StatusOr<ModelSample> ModelFeaturizer::Featurize(
    const Task& task, const std::vector<StateValue>& state,
    const std::vector<double>& pair_scores) const {
  const size_t expected = config_.use_concepts ? CountPairs(task) : 0;
  if (pair_scores.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat(pair_scores.size(), " pair scores for a task with ",
                     expected, " concept pairs"));
  }
  return FeaturizeWith(task, state,
                       [&](int pair_index, ComponentType, const std::string&,
                           const std::string&) -> std::optional<double> {
                         return pair_scores[pair_index];
                       });
}

size_t ModelFeaturizer::CountPairs(const Task& task) const {
  size_t count = 0;
  for (ComponentType type : kAllComponentTypes) {
    count += task.Items(type).size() * vocabulary_.ConceptsOf(type).size();
  }
  return count;
}

absl::StatusOr<ModelSample> ModelFeaturizer::FeaturizeWith(
    const Task& task, const std::vector<StateValue>& state,
    ScoreLookup scores) const {
  const size_t num_states = vocabulary_.state_variables.size();
  if (state.size() != num_states) {
    return absl::InvalidArgumentError(
        absl::StrCat("state has ", state.size(), " values; the vocabulary has ",
                     num_states, " state variables"));
  }
  size_t num_items = 0;
  for (ComponentType type : kAllComponentTypes) {
    num_items += task.Items(type).size();
  }
  ModelSample sample;
  const size_t num_tokens =
      1 + (config_.use_concepts ? CountPairs(task) : num_items) + num_states;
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
    RETURN_IF_ERROR(AddItemTokens(task, sample));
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

absl::Status ModelFeaturizer::AddItemTokens(const Task& task,
                                            ModelSample& sample) const {
  if (item_embedder_ == nullptr) {
    return absl::FailedPreconditionError(
        "a no-concepts model needs a text embedder to embed item texts");
  }
  std::vector<std::string> texts;
  for (ComponentType type : kAllComponentTypes) {
    const absl::Span<const std::string> items = task.Items(type);
    for (size_t i = 0; i < items.size(); ++i) {
      sample.tokens.push_back({nn::TokenKind::kConcept, static_cast<int>(type),
                               static_cast<int>(texts.size()), 0, 1.0f});
      sample.origins.push_back(
          {nn::TokenKind::kConcept, type, static_cast<int>(i), -1, -1});
      texts.push_back(items[i]);
    }
  }
  ASSIGN_OR_RETURN(const std::vector<std::vector<float>> vectors,
                   item_embedder_->Embed(texts));
  const int dimension = item_embedder_->dimension();
  sample.own_texts.resize(static_cast<int>(texts.size()), dimension);
  for (size_t i = 0; i < vectors.size(); ++i) {
    for (int j = 0; j < dimension; ++j) sample.own_texts(i, j) = vectors[i][j];
  }
  return absl::OkStatus();
}

std::vector<int> ModelFeaturizer::ExplanationPositions(
    const ModelSample& sample, const Datapoint& datapoint,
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

}  // namespace taaco
