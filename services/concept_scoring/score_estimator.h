#ifndef TAACO_SERVICES_CONCEPT_SCORING_SCORE_ESTIMATOR_H_
#define TAACO_SERVICES_CONCEPT_SCORING_SCORE_ESTIMATOR_H_

#include <array>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "common/core/domain/task_types.h"
#include "common/core/text/text_embedder.h"
#include "services/concept_scoring/score_cache.h"

namespace taaco {

struct EstimateNeighbour {
  std::string component;
  double similarity = 0;
  double score = 0;
};

struct ScoreEstimate {
  double score = 0;
  // Empty when the estimate fell back to the concept's mean.
  std::vector<EstimateNeighbour> neighbours;
};

struct ScoreEstimatorOptions {
  int max_neighbours = 5;
  // Below this similarity a cached component says nothing about the query.
  double min_similarity = 0.35;
  // Weights are similarity^sharpness: close neighbours dominate.
  double sharpness = 3.0;
};

// The offline commonsense step: a pair nobody rated gets the
// similarity-weighted mean of the same concept's scores on the most similar
// rated components of the same type ("steel mug" borrows from "mug"), or the
// concept's mean score when nothing is similar enough. Similarity is the
// larger of the embeddings' cosine and a word-overlap score that favours a
// shared head word. Immutable after Build; thread-safe to query.
class ScoreEstimator {
 public:
  ScoreEstimator(const TextEmbedder& embedder,
                 ScoreEstimatorOptions options = {});

  // Indexes `ratings` (normalized texts; several scorers may be mixed, the
  // first rating of a pair wins).
  void Build(const std::vector<CachedRating>& ratings);

  // Estimates the pair; `exclude_component` is left out of both the
  // neighbours and the concept mean (for leave-one-out evaluation).
  ScoreEstimate Estimate(ComponentType type, absl::string_view component,
                         absl::string_view concept_text,
                         absl::string_view exclude_component = {}) const;

  // Leave-one-component-out over everything indexed: every rated pair is
  // estimated without its component. Mean absolute errors in score units.
  struct Evaluation {
    int64_t pairs = 0;
    double estimator_mae = 0;
    double concept_mean_mae = 0;
    double neighbour_fraction = 0;  // answered from neighbours, not the mean
  };
  Evaluation EvaluateLeaveOneComponentOut() const;

 private:
  // What similarity needs of a component text, computed once per text.
  struct TextFeatures {
    std::vector<float> embedding;
    std::vector<std::string> words;  // distinct, sorted
    std::string head;                // the last word
  };
  TextFeatures Features(absl::string_view text) const;
  // In [0, 1]: the larger of the embeddings' cosine and the word overlap.
  static double Similarity(const TextFeatures& a, const TextFeatures& b);

  struct TypeIndex {
    std::vector<std::string> components;
    std::vector<TextFeatures> features;
    absl::flat_hash_map<std::string, int> component_index;
    // concept -> component index -> score
    absl::flat_hash_map<std::string, absl::flat_hash_map<int, double>> scores;
  };

  const TextEmbedder& embedder_;
  ScoreEstimatorOptions options_;
  std::array<TypeIndex, kNumComponentTypes> index_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_SCORE_ESTIMATOR_H_
