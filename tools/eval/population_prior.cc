#include "tools/eval/population_prior.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/vocabulary_union.h"
#include "common/util/status_macros.h"

namespace taaco::eval {

PopulationPriors::PopulationPriors(std::vector<PriorContributor> contributors,
                                   const ModelConfig& config,
                                   const ConceptScoreTable& scores,
                                   const TextEmbedder& embedder)
    : contributors_(std::move(contributors)),
      config_(config),
      scores_(scores),
      embedder_(embedder) {}

absl::StatusOr<const ModelSnapshot*> PopulationPriors::Get(
    const std::string& persona, int seed) {
  Entry* entry;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::unique_ptr<Entry>& slot = entries_[{persona, seed}];
    if (slot == nullptr) slot = std::make_unique<Entry>();
    entry = slot.get();
  }
  std::call_once(entry->once, [&] { entry->trainer = Train(persona, seed); });
  if (!entry->trainer.ok()) return entry->trainer.status();
  return &(*entry->trainer)->snapshot();
}

absl::StatusOr<std::unique_ptr<ModelTrainer>> PopulationPriors::Train(
    const std::string& persona, int seed) const {
  std::vector<const Vocabulary*> vocabularies;
  for (const PriorContributor& contributor : contributors_) {
    if (contributor.name != persona) {
      vocabularies.push_back(contributor.vocabulary);
    }
  }
  if (vocabularies.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("no prior contributor besides ", persona));
  }
  const Vocabulary vocabulary = UnionVocabulary(vocabularies);
  std::vector<Datapoint> datapoints;
  for (const PriorContributor& contributor : contributors_) {
    if (contributor.name == persona) continue;
    ASSIGN_OR_RETURN(std::vector<Datapoint> points,
                     ExpandForTraining(*contributor.feedback, vocabulary));
    datapoints.insert(datapoints.end(), points.begin(), points.end());
  }
  ModelConfig config = config_;
  config.seed = 1000 * seed + 29;
  ASSIGN_OR_RETURN(std::unique_ptr<ModelTrainer> trainer,
                   ModelTrainer::Create(config, vocabulary, embedder_));
  RETURN_IF_ERROR(trainer->Train(datapoints, scores_).status());
  return trainer;
}

}  // namespace taaco::eval
