#include "tools/eval/score_calibration.h"

#include <algorithm>
#include <optional>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "common/core/text/embedding_similarity.h"
#include "common/util/text_normalization.h"

namespace taaco {

ConceptScoreTable CalibrateScores(const ConceptScoreTable& base,
                                  const std::vector<TaskFeedback>& training,
                                  const std::vector<TaskFeedback>& test,
                                  double similarity_threshold,
                                  const HashedNgramEmbedder& embedder) {
  ConceptScoreTable table = base;
  std::vector<ConceptPair> named;
  absl::flat_hash_set<std::string> named_keys;
  for (const TaskFeedback& task : training) {
    for (const PreferenceLevel& level : task.levels) {
      for (const auto* list :
           {&level.explanations, &level.opposing_explanations}) {
        for (const ConceptPair& pair : *list) {
          if (named_keys
                  .insert(ConceptScoreTable::Key(pair.type, pair.item,
                                                 pair.concept_text))
                  .second) {
            named.push_back(pair);
          }
        }
      }
    }
  }
  // Components that will be scored: every item of the training and test
  // tasks (their texts are inputs, not labels), each once.
  struct Component {
    ComponentType type;
    std::string item;
    std::string normalized;
    std::vector<float> embedding;  // embedded once, compared many times
  };
  std::vector<Component> components;
  absl::flat_hash_set<std::string> component_keys;
  for (const auto* tasks : {&training, &test}) {
    for (const TaskFeedback& task : *tasks) {
      for (ComponentType type : kAllComponentTypes) {
        for (const std::string& item : task.task.Items(type)) {
          std::string normalized = NormalizeText(item);
          if (!component_keys
                   .insert(
                       absl::StrCat(static_cast<int>(type), "|", normalized))
                   .second) {
            continue;
          }
          components.push_back(
              {type, item, std::move(normalized), embedder.EmbedOne(item)});
        }
      }
    }
  }
  // (component, concept) -> the highest similarity of a named item.
  absl::flat_hash_map<std::pair<size_t, std::string>, double> pulls;
  for (const ConceptPair& pair : named) {
    const std::vector<float> named_vector = embedder.EmbedOne(pair.item);
    const std::string named_item = NormalizeText(pair.item);
    const std::string named_concept = NormalizeText(pair.concept_text);
    for (size_t c = 0; c < components.size(); ++c) {
      const Component& component = components[c];
      if (component.type != pair.type || component.normalized == named_item) {
        continue;
      }
      const double similarity =
          EmbeddingSimilarity(named_vector, component.embedding);
      if (similarity < similarity_threshold) continue;
      double& pull = pulls[{c, named_concept}];
      pull = std::max(pull, similarity);
    }
  }
  for (const auto& [key, similarity] : pulls) {
    const Component& component = components[key.first];
    const std::optional<double> score =
        table.Find(component.type, component.item, key.second);
    if (!score.has_value()) continue;
    table.Set(component.type, component.item, key.second,
              *score + similarity * (1.0 - *score));
  }
  for (const ConceptPair& pair : named) {
    table.Set(pair.type, pair.item, pair.concept_text, 1.0);
  }
  return table;
}

}  // namespace taaco
