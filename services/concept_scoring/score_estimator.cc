#include "services/concept_scoring/score_estimator.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include "absl/strings/str_split.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/text/embedding_similarity.h"

namespace taaco {
namespace {

// Jaccard overlap of the words, raised when the last words (the head noun of
// an English compound: "steel mug", "coffee mug") agree.
double WordOverlap(const std::vector<std::string>& words_a,
                   absl::string_view head_a,
                   const std::vector<std::string>& words_b,
                   absl::string_view head_b) {
  if (words_a.empty() || words_b.empty()) return 0;
  std::vector<std::string> shared;
  std::set_intersection(words_a.begin(), words_a.end(), words_b.begin(),
                        words_b.end(), std::back_inserter(shared));
  const double jaccard = static_cast<double>(shared.size()) /
                         (words_a.size() + words_b.size() - shared.size());
  return std::min(1.0, head_a == head_b ? 0.5 + 0.5 * jaccard : jaccard);
}

}  // namespace

ScoreEstimator::ScoreEstimator(const TextEmbedder& embedder,
                               ScoreEstimatorOptions options)
    : embedder_(embedder), options_(options) {}

ScoreEstimator::TextFeatures ScoreEstimator::Features(
    absl::string_view text) const {
  TextFeatures features;
  absl::StatusOr<std::vector<std::vector<float>>> vectors =
      embedder_.Embed({std::string(text)});
  if (vectors.ok() && !vectors->empty())
    features.embedding = std::move((*vectors)[0]);
  for (absl::string_view word : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    features.words.emplace_back(word);
  }
  if (!features.words.empty()) features.head = features.words.back();
  std::sort(features.words.begin(), features.words.end());
  features.words.erase(
      std::unique(features.words.begin(), features.words.end()),
      features.words.end());
  return features;
}

void ScoreEstimator::Build(const std::vector<CachedRating>& ratings) {
  for (TypeIndex& index : index_) index = TypeIndex();
  for (const CachedRating& rating : ratings) {
    TypeIndex& index = index_[static_cast<int>(rating.type)];
    auto [it, inserted] = index.component_index.try_emplace(
        rating.component, static_cast<int>(index.components.size()));
    if (inserted) {
      index.components.push_back(rating.component);
      index.features.push_back(Features(rating.component));
    }
    index.scores[rating.concept_text].try_emplace(
        it->second, ConceptScoreTable::RatingToScore(rating.rating));
  }
}

double ScoreEstimator::Similarity(const TextFeatures& a,
                                  const TextFeatures& b) {
  return std::clamp(std::max(EmbeddingSimilarity(a.embedding, b.embedding),
                             WordOverlap(a.words, a.head, b.words, b.head)),
                    0.0, 1.0);
}

ScoreEstimate ScoreEstimator::Estimate(
    ComponentType type, absl::string_view component,
    absl::string_view concept_text, absl::string_view exclude_component) const {
  const TypeIndex& index = index_[static_cast<int>(type)];
  ScoreEstimate estimate;
  auto concept_it = index.scores.find(concept_text);
  if (concept_it == index.scores.end() || concept_it->second.empty()) {
    // A concept nobody rated: the middle of the scale, the least committal.
    estimate.score = 0.5;
    return estimate;
  }
  const auto& scores = concept_it->second;
  int excluded = -1;
  if (!exclude_component.empty()) {
    auto it = index.component_index.find(exclude_component);
    if (it != index.component_index.end()) excluded = it->second;
  }
  double mean = 0;
  int count = 0;
  for (const auto& [component_id, score] : scores) {
    if (component_id == excluded) continue;
    mean += score;
    ++count;
  }
  estimate.score = count > 0 ? mean / count : 0.5;

  const TextFeatures query = Features(component);
  std::vector<EstimateNeighbour> candidates;
  for (const auto& [component_id, score] : scores) {
    if (component_id == excluded) continue;
    const double similarity = Similarity(query, index.features[component_id]);
    if (similarity >= options_.min_similarity) {
      candidates.push_back({index.components[component_id], similarity, score});
    }
  }
  if (candidates.empty()) return estimate;
  const size_t keep =
      std::min(candidates.size(), static_cast<size_t>(options_.max_neighbours));
  std::partial_sort(
      candidates.begin(), candidates.begin() + keep, candidates.end(),
      [](const EstimateNeighbour& x, const EstimateNeighbour& y) {
        return x.similarity != y.similarity ? x.similarity > y.similarity
                                            : x.component < y.component;
      });
  candidates.resize(keep);
  double weighted = 0;
  double total_weight = 0;
  for (const EstimateNeighbour& neighbour : candidates) {
    const double weight = std::pow(neighbour.similarity, options_.sharpness);
    weighted += weight * neighbour.score;
    total_weight += weight;
  }
  estimate.score = weighted / total_weight;
  estimate.neighbours = std::move(candidates);
  return estimate;
}

ScoreEstimator::Evaluation ScoreEstimator::EvaluateLeaveOneComponentOut()
    const {
  Evaluation evaluation;
  double estimator_error = 0;
  double mean_error = 0;
  int64_t from_neighbours = 0;
  for (ComponentType type : kAllComponentTypes) {
    const TypeIndex& index = index_[static_cast<int>(type)];
    for (const auto& [concept_text, scores] : index.scores) {
      double total = 0;
      for (const auto& [id, score] : scores) total += score;
      for (const auto& [id, score] : scores) {
        if (scores.size() < 2) continue;
        const double loo_mean = (total - score) / (scores.size() - 1);
        const ScoreEstimate estimate = Estimate(
            type, index.components[id], concept_text, index.components[id]);
        estimator_error += std::abs(estimate.score - score);
        mean_error += std::abs(loo_mean - score);
        from_neighbours += estimate.neighbours.empty() ? 0 : 1;
        ++evaluation.pairs;
      }
    }
  }
  if (evaluation.pairs > 0) {
    evaluation.estimator_mae = estimator_error / evaluation.pairs;
    evaluation.concept_mean_mae = mean_error / evaluation.pairs;
    evaluation.neighbour_fraction =
        static_cast<double>(from_neighbours) / evaluation.pairs;
  }
  return evaluation;
}

}  // namespace taaco
