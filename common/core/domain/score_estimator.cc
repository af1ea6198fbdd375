#include "common/core/domain/score_estimator.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>

#include "Eigen/Cholesky"
#include "Eigen/Core"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/core/text/content_words.h"
#include "common/core/text/embedding_similarity.h"
#include "common/core/text/wordnet_senses.h"
#include "common/util/fnv_hash.h"

namespace taaco {
namespace {

constexpr int kFeatureDimension = 1024;
// The spread of a score about which nothing is known: uniform on [0, 1].
const double kUniformSpread = std::sqrt(1.0 / 12.0);

// Adds `weight` at the feature's signed bucket of `out`.
void AddHashed(absl::string_view feature, float weight,
               std::vector<float>& out) {
  uint64_t hash = Fnv1a64(feature, 0x5eed);
  hash ^= hash >> 33;
  hash *= 0xff51afd7ed558ccdULL;
  hash ^= hash >> 33;
  out[hash % out.size()] += (hash >> 63) ? -weight : weight;
}

// out += weight * part / |part|.
void AddNormalized(const std::vector<float>& part, double weight,
                   std::vector<float>& out) {
  double norm = 0;
  for (float v : part) norm += double{v} * v;
  if (norm <= 0 || weight <= 0) return;
  const float scale = static_cast<float>(weight / std::sqrt(norm));
  for (size_t i = 0; i < out.size(); ++i) out[i] += scale * part[i];
}

double Dot(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return 0;
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) sum += double{a[i]} * b[i];
  return sum;
}

// Jaccard overlap of the words, raised when the last words (the head noun of
// an English compound: "steel mug", "coffee mug") agree (kNeighbourMean).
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

// Ranks with ties at their average rank, 1-based.
std::vector<double> AverageRanks(const std::vector<double>& values) {
  std::vector<size_t> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return values[a] < values[b]; });
  std::vector<double> ranks(values.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && values[order[j + 1]] == values[order[i]]) {
      ++j;
    }
    const double rank = (i + j) / 2.0 + 1;
    for (size_t k = i; k <= j; ++k) ranks[order[k]] = rank;
    i = j + 1;
  }
  return ranks;
}

double Pearson(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = x.size();
  if (n < 2) return 0;
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0;
}

double Spearman(const std::vector<double>& x, const std::vector<double>& y) {
  return Pearson(AverageRanks(x), AverageRanks(y));
}

}  // namespace

ScoreEstimatorOptions NeighbourMeanOptions() {
  ScoreEstimatorOptions options;
  options.method = EstimatorMethod::kNeighbourMean;
  options.max_neighbours = 5;
  options.min_similarity = 0.35;
  return options;
}

ScoreEstimatorOptions WordNetOptions() {
  ScoreEstimatorOptions options;
  options.sense_weight = 2.0;
  options.max_neighbours = 16;
  return options;
}

ScoreEstimator::ScoreEstimator(ScoreEstimatorOptions options)
    : options_(options) {}

ScoreEstimator::TextFeatures ScoreEstimator::Features(
    absl::string_view text) const {
  TextFeatures features;
  if (options_.method == EstimatorMethod::kNeighbourMean) {
    features.embedding = mean_embedder_.EmbedOne(text);
    for (absl::string_view word :
         absl::StrSplit(text, ' ', absl::SkipEmpty())) {
      features.words.emplace_back(word);
    }
    if (!features.words.empty()) features.head = features.words.back();
    std::sort(features.words.begin(), features.words.end());
    features.words.erase(
        std::unique(features.words.begin(), features.words.end()),
        features.words.end());
    return features;
  }
  std::vector<std::string> stems = ContentWordStems(text);
  if (stems.empty()) {
    // Only function words ("on"): they are all there is to compare.
    stems = absl::StrSplit(text, ' ', absl::SkipEmpty());
  }
  std::vector<float> words(kFeatureDimension, 0.0f);
  std::vector<float> grams(kFeatureDimension, 0.0f);
  std::vector<std::string> distinct = stems;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  for (const std::string& stem : distinct) {
    AddHashed(absl::StrCat("w:", stem), 1.0f, words);
  }
  const std::string padded = absl::StrCat(" ", absl::StrJoin(stems, " "), " ");
  for (size_t n = 3; n <= 5; ++n) {
    for (size_t i = 0; i + n <= padded.size(); ++i) {
      AddHashed(absl::StrCat("c:", absl::string_view(padded).substr(i, n)),
                1.0f, grams);
    }
  }
  std::vector<float> senses(kFeatureDimension, 0.0f);
  if (options_.sense_weight > 0) {
    for (const WordSense& sense : WordSenses(text, options_.senses)) {
      AddHashed(absl::StrCat("s:", sense.synset),
                static_cast<float>(sense.weight), senses);
    }
  }
  std::vector<float> combined(kFeatureDimension, 0.0f);
  AddNormalized(words, options_.word_weight, combined);
  AddNormalized(grams, options_.char_ngram_weight, combined);
  AddNormalized(senses, options_.sense_weight, combined);
  features.vector.assign(kFeatureDimension, 0.0f);
  AddNormalized(combined, 1.0, features.vector);
  return features;
}

double ScoreEstimator::Similarity(const TextFeatures& a,
                                  const TextFeatures& b) const {
  if (options_.method == EstimatorMethod::kNeighbourMean) {
    return std::clamp(std::max(EmbeddingSimilarity(a.embedding, b.embedding),
                               WordOverlap(a.words, a.head, b.words, b.head)),
                      0.0, 1.0);
  }
  return std::clamp(Dot(a.vector, b.vector), -1.0, 1.0);
}

void ScoreEstimator::Build(const std::vector<RatedComponentScore>& ratings) {
  for (TypeIndex& index : index_) index = TypeIndex();
  for (const RatedComponentScore& rating : ratings) {
    TypeIndex& index = index_[static_cast<int>(rating.type)];
    auto [it, inserted] = index.component_index.try_emplace(
        rating.component, static_cast<int>(index.components.size()));
    if (inserted) {
      index.components.push_back(rating.component);
      index.features.push_back(Features(rating.component));
    }
    ConceptRatings& concept_ratings = index.concepts[rating.concept_text];
    if (concept_ratings.by_component.try_emplace(it->second, rating.score)
            .second) {
      concept_ratings.sum += rating.score;
      concept_ratings.sum_squares += rating.score * rating.score;
    }
  }
}

ScoreEstimator::Query ScoreEstimator::Prepare(
    ComponentType type, absl::string_view component,
    absl::string_view exclude_component) const {
  const TypeIndex& index = index_[static_cast<int>(type)];
  Query query;
  query.type_ = type;
  if (!exclude_component.empty()) {
    auto it = index.component_index.find(exclude_component);
    if (it != index.component_index.end()) query.excluded_ = it->second;
  }
  const TextFeatures features = Features(component);
  query.similarity_.resize(index.components.size());
  for (size_t i = 0; i < index.components.size(); ++i) {
    query.similarity_[i] =
        static_cast<float>(Similarity(features, index.features[i]));
  }
  return query;
}

ScoreEstimate ScoreEstimator::Estimate(
    ComponentType type, absl::string_view component,
    absl::string_view concept_text, absl::string_view exclude_component) const {
  return Estimate(Prepare(type, component, exclude_component), concept_text);
}

ScoreEstimate ScoreEstimator::Estimate(const Query& query,
                                       absl::string_view concept_text) const {
  const TypeIndex& index = index_[static_cast<int>(query.type_)];
  auto it = index.concepts.find(concept_text);
  if (it == index.concepts.end()) {
    // A concept nobody rated: the middle of the scale, the least committal.
    ScoreEstimate estimate;
    estimate.spread = kUniformSpread;
    return estimate;
  }
  return Regress(index, it->second, query);
}

ScoreEstimate ScoreEstimator::Regress(const TypeIndex& index,
                                      const ConceptRatings& ratings,
                                      const Query& query) const {
  ScoreEstimate estimate;
  double count = static_cast<double>(ratings.by_component.size());
  double sum = ratings.sum, sum_squares = ratings.sum_squares;
  if (auto excluded = ratings.by_component.find(query.excluded_);
      excluded != ratings.by_component.end()) {
    count -= 1;
    sum -= excluded->second;
    sum_squares -= excluded->second * excluded->second;
  }
  if (count <= 0) {
    estimate.spread = kUniformSpread;
    return estimate;
  }
  // The mean, not the median, though ratings are skewed (most components
  // get 1 for most concepts): a model reads an estimate biased low as
  // evidence that a risk is absent.
  const double mean = sum / count;
  // A concept rated alike everywhere still leaves some doubt for a new
  // component.
  const double concept_sd =
      std::sqrt(std::max(sum_squares / count - mean * mean, 0.0025));
  estimate.score = mean;
  estimate.spread = concept_sd * std::sqrt(1 + options_.noise);

  std::vector<EstimateNeighbour> candidates;
  std::vector<int> candidate_ids;
  for (const auto& [component_id, score] : ratings.by_component) {
    if (component_id == query.excluded_) continue;
    const double similarity = query.similarity_[component_id];
    if (similarity >= options_.min_similarity) {
      candidates.push_back({index.components[component_id], similarity, score});
      candidate_ids.push_back(component_id);
    }
  }
  if (candidates.empty()) return estimate;
  std::vector<size_t> order(candidates.size());
  std::iota(order.begin(), order.end(), 0);
  const size_t keep =
      std::min(order.size(), static_cast<size_t>(options_.max_neighbours));
  std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                    [&](size_t x, size_t y) {
                      const EstimateNeighbour& a = candidates[x];
                      const EstimateNeighbour& b = candidates[y];
                      return a.similarity != b.similarity
                                 ? a.similarity > b.similarity
                                 : a.component < b.component;
                    });
  order.resize(keep);
  for (size_t i : order) estimate.neighbours.push_back(candidates[i]);

  if (options_.method == EstimatorMethod::kNeighbourMean) {
    double weighted = 0, total_weight = 0;
    for (const EstimateNeighbour& neighbour : estimate.neighbours) {
      const double weight = std::pow(std::max(neighbour.similarity, 0.0),
                                     options_.mean_sharpness);
      weighted += weight * neighbour.score;
      total_weight += weight;
    }
    if (total_weight > 0) estimate.score = weighted / total_weight;
    estimate.uncertainty =
        std::clamp(1 - estimate.neighbours.front().similarity, 0.0, 1.0);
    estimate.spread =
        concept_sd *
        std::sqrt(estimate.uncertainty * estimate.uncertainty + options_.noise);
    return estimate;
  }

  // Kriging around the concept's mean: K (neighbours' kernel, rating noise
  // on the diagonal), k (query to neighbours).
  const int m = static_cast<int>(keep);
  const double gamma = options_.kernel_sharpness;
  Eigen::MatrixXd kernel(m, m);
  Eigen::VectorXd to_query(m), residual(m);
  for (int i = 0; i < m; ++i) {
    const int id_i = candidate_ids[order[i]];
    to_query(i) = std::exp(gamma * (query.similarity_[id_i] - 1.0));
    residual(i) = estimate.neighbours[i].score - mean;
    kernel(i, i) = 1.0 + options_.noise;
    for (int j = 0; j < i; ++j) {
      const int id_j = candidate_ids[order[j]];
      const double similarity =
          Similarity(index.features[id_i], index.features[id_j]);
      kernel(i, j) = kernel(j, i) = std::exp(gamma * (similarity - 1.0));
    }
  }
  const Eigen::LLT<Eigen::MatrixXd> factor(kernel);
  if (factor.info() != Eigen::Success) return estimate;  // the mean
  const Eigen::VectorXd weights = factor.solve(residual);
  const Eigen::VectorXd whitened = factor.matrixL().solve(to_query);
  const double explained = std::clamp(whitened.squaredNorm(), 0.0, 1.0);
  estimate.score = std::clamp(mean + to_query.dot(weights), 0.0, 1.0);
  estimate.uncertainty = std::sqrt(1.0 - explained);
  estimate.spread = concept_sd * std::sqrt(1.0 - explained + options_.noise);
  return estimate;
}

ScoreEstimator::Evaluation ScoreEstimator::EvaluateLeaveOneComponentOut()
    const {
  Evaluation evaluation;
  double estimator_error = 0, mean_error = 0, uncertainty = 0, signed_error = 0;
  int64_t from_neighbours = 0, within_spread = 0;
  std::vector<double> estimates, truths;
  // Per concept (type and text), for the within-concept correlation.
  absl::flat_hash_map<std::string,
                      std::pair<std::vector<double>, std::vector<double>>>
      by_concept;
  for (ComponentType type : kAllComponentTypes) {
    const TypeIndex& index = index_[static_cast<int>(type)];
    for (size_t id = 0; id < index.components.size(); ++id) {
      const Query query =
          Prepare(type, index.components[id], index.components[id]);
      for (const auto& [concept_text, ratings] : index.concepts) {
        auto rated = ratings.by_component.find(static_cast<int>(id));
        if (rated == ratings.by_component.end() ||
            ratings.by_component.size() < 2) {
          continue;
        }
        const double truth = rated->second;
        const double loo_mean =
            (ratings.sum - truth) / (ratings.by_component.size() - 1);
        const ScoreEstimate estimate = Regress(index, ratings, query);
        const double error = std::abs(estimate.score - truth);
        estimator_error += error;
        signed_error += estimate.score - truth;
        mean_error += std::abs(loo_mean - truth);
        uncertainty += estimate.uncertainty;
        within_spread += error <= estimate.spread ? 1 : 0;
        from_neighbours += estimate.neighbours.empty() ? 0 : 1;
        estimates.push_back(estimate.score);
        truths.push_back(truth);
        auto& [concept_estimates, concept_truths] = by_concept[absl::StrCat(
            ComponentTypeName(type), "\x1f", concept_text)];
        concept_estimates.push_back(estimate.score);
        concept_truths.push_back(truth);
        ++evaluation.pairs;
      }
    }
  }
  if (evaluation.pairs == 0) return evaluation;
  const double pairs = static_cast<double>(evaluation.pairs);
  evaluation.estimator_mae = estimator_error / pairs;
  evaluation.concept_mean_mae = mean_error / pairs;
  evaluation.mean_signed_error = signed_error / pairs;
  evaluation.neighbour_fraction = from_neighbours / pairs;
  evaluation.within_one_spread = within_spread / pairs;
  evaluation.mean_uncertainty = uncertainty / pairs;
  evaluation.spearman = Spearman(estimates, truths);
  double within = 0;
  int concepts = 0;
  for (const auto& [key, values] : by_concept) {
    if (values.first.size() < 3) continue;
    within += Spearman(values.first, values.second);
    ++concepts;
  }
  if (concepts > 0) evaluation.spearman_within_concept = within / concepts;
  return evaluation;
}

}  // namespace taaco
