#ifndef TAACO_COMMON_CORE_DOMAIN_SCORE_ESTIMATOR_H_
#define TAACO_COMMON_CORE_DOMAIN_SCORE_ESTIMATOR_H_

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/core/text/wordnet_senses.h"

namespace taaco {

struct EstimateNeighbour {
  std::string component;
  double similarity = 0;
  double score = 0;
};

struct ScoreEstimate {
  double score = 0.5;
  // How far the rating could be from `score`: a standard deviation in score
  // units.
  double spread = 0;
  // In [0, 1]: how little the rated components pin this score down, as a
  // share of the concept's own spread over all components. 0: as good as a
  // rating of a component with the same words; 1: nothing similar is rated
  // (the estimate is the concept's mean).
  double uncertainty = 1;
  // The rated components the estimate drew on, most similar first; empty
  // when it fell back to the concept's mean.
  std::vector<EstimateNeighbour> neighbours;
};

enum class EstimatorMethod {
  // Gaussian-process regression over the most similar rated components of
  // the same type (the shipped method).
  kLocalGaussianProcess,
  // The similarity-weighted mean of the nearest components' scores, with
  // similarity from the model's hashed n-gram embedding and whole-word
  // overlap: kept to measure the regression against.
  kNeighbourMean,
};

// The defaults were chosen by leave-one-component-out error on the
// dataset's ratings among configurations whose estimates are unbiased
// (docs/evaluation.md, "Estimated scores").
struct ScoreEstimatorOptions {
  EstimatorMethod method = EstimatorMethod::kLocalGaussianProcess;
  int max_neighbours = 8;
  // Below this cosine a rated component says nothing about the query.
  double min_similarity = 0.2;
  // Kernel exp(sharpness * (cosine - 1)): how fast relatedness falls off.
  double kernel_sharpness = 1.0;
  // Disagreement of near-identical components' ratings, as a share of the
  // concept's variance (a rating is itself a noisy judgement).
  double noise = 0.05;
  // The text features' parts, each L2-normalized before weighting: stemmed
  // content words, character 3-5-grams of the stemmed text.
  double word_weight = 1.0;
  double char_ngram_weight = 0.7;
  // WordNet's senses of the words and their hypernyms (WordSenses), which
  // relate different words for related things. Off by default: it lowers
  // the error on average but draws every kind of cleaning near vacuuming
  // (docs/evaluation.md, "The estimator"); WordNetOptions() turns it on.
  double sense_weight = 0.0;
  WordSenseOptions senses;
  // kNeighbourMean: weights are similarity^sharpness.
  double mean_sharpness = 3.0;
};

// kNeighbourMean with its own configuration: five neighbours of similarity
// 0.35 or more, the concept's mean otherwise.
ScoreEstimatorOptions NeighbourMeanOptions();

// kLocalGaussianProcess with WordNet's senses weighted 2 and at most 16
// neighbours, the lowest leave-one-component-out error measured.
ScoreEstimatorOptions WordNetOptions();

// The offline commonsense step: a (component, concept) pair nobody rated is
// estimated from the same concept's ratings of similar components of the
// same type ("vacuuming the bedroom" from "vacuum cleaning the living room
// carpets"). The method is Gaussian-process regression (kriging) around the
// concept's mean over the `max_neighbours` most similar rated components,
// with a kernel on stemmed-word and character n-gram features; it also
// says how uncertain each estimate is, which a model's confidence must
// reflect. Immutable after Build; thread-safe to query.
class ScoreEstimator {
 public:
  explicit ScoreEstimator(ScoreEstimatorOptions options = {});

  // Indexes `ratings` (the first rating of a pair wins).
  void Build(const std::vector<RatedComponentScore>& ratings);

  // A component text's similarities to everything indexed of its type,
  // computed once for all the concepts asked about it.
  class Query {
   private:
    friend class ScoreEstimator;
    ComponentType type_ = ComponentType::kAction;
    int excluded_ = -1;
    std::vector<float> similarity_;  // per indexed component of the type
  };
  // `exclude_component` is left out of the neighbours and of the concept's
  // statistics (for leave-one-out evaluation).
  Query Prepare(ComponentType type, absl::string_view component,
                absl::string_view exclude_component = {}) const;
  ScoreEstimate Estimate(const Query& query,
                         absl::string_view concept_text) const;
  // Prepare + Estimate for one pair.
  ScoreEstimate Estimate(ComponentType type, absl::string_view component,
                         absl::string_view concept_text,
                         absl::string_view exclude_component = {}) const;

  // Leave-one-component-out over everything indexed: every rated pair is
  // estimated without its component, against the dataset's rating.
  struct Evaluation {
    int64_t pairs = 0;
    double estimator_mae = 0;     // score units
    double concept_mean_mae = 0;  // the concept's mean as the estimate
    // Mean of estimate - rating: a model fed estimates biased one way reads
    // them as evidence (a risk underestimated looks like no risk).
    double mean_signed_error = 0;
    // Spearman rank correlation of estimates with ratings, over all pairs,
    // and the mean over concepts of the correlation across components (how
    // well the estimator orders components for one concept).
    double spearman = 0;
    double spearman_within_concept = 0;
    double neighbour_fraction = 0;  // answered from neighbours, not the mean
    // Share of errors within one `spread`: about 0.68 if the spread is an
    // honest standard deviation.
    double within_one_spread = 0;
    double mean_uncertainty = 0;
  };
  Evaluation EvaluateLeaveOneComponentOut() const;

 private:
  struct TextFeatures {
    std::vector<float> vector;       // kLocalGaussianProcess
    std::vector<float> embedding;    // kNeighbourMean
    std::vector<std::string> words;  // kNeighbourMean: distinct, sorted
    std::string head;                // kNeighbourMean: the last word
  };
  TextFeatures Features(absl::string_view text) const;
  double Similarity(const TextFeatures& a, const TextFeatures& b) const;

  struct ConceptRatings {
    absl::flat_hash_map<int, double> by_component;
    double sum = 0;
    double sum_squares = 0;
  };
  struct TypeIndex {
    std::vector<std::string> components;
    std::vector<TextFeatures> features;
    absl::flat_hash_map<std::string, int> component_index;
    absl::flat_hash_map<std::string, ConceptRatings> concepts;
  };
  ScoreEstimate Regress(const TypeIndex& index, const ConceptRatings& ratings,
                        const Query& query) const;

  ScoreEstimatorOptions options_;
  HashedNgramEmbedder mean_embedder_;
  std::array<TypeIndex, kNumComponentTypes> index_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_SCORE_ESTIMATOR_H_
