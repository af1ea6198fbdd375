#ifndef TAACO_COMMON_CORE_DOMAIN_DATASET_LOADER_H_
#define TAACO_COMMON_CORE_DOMAIN_DATASET_LOADER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"

namespace taaco {

// One rating line of concept_scores/<type>.jsonl.
struct RatingRecord {
  ComponentType type = ComponentType::kAction;
  std::string item;
  std::string concept_text;
  int rating = 1;
};

// Parses an all_concepts.json / concepts.json document.
absl::StatusOr<Vocabulary> ParseVocabularyJson(absl::string_view json_text);

// Parses a preferences.jsonl document: one task per non-empty line.
absl::StatusOr<std::vector<TaskFeedback>> ParsePreferencesJsonl(
    absl::string_view jsonl_text);

// Parses one concept_scores/<type>.jsonl document.
absl::StatusOr<std::vector<RatingRecord>> ParseRatingsJsonl(
    ComponentType type, absl::string_view jsonl_text);

// The public dataset on disk (see its README).
class TaacoDataset {
 public:
  explicit TaacoDataset(std::string data_dir)
      : data_dir_(std::move(data_dir)) {}

  const std::string& data_dir() const { return data_dir_; }

  // concepts.json: the factory vocabulary.
  absl::StatusOr<Vocabulary> LoadFactoryVocabulary() const;
  // personas/<persona>/all_concepts.json.
  absl::StatusOr<Vocabulary> LoadPersonaVocabulary(
      const std::string& persona) const;
  // personas/<persona>/preferences.jsonl.
  absl::StatusOr<std::vector<TaskFeedback>> LoadPersonaFeedback(
      const std::string& persona) const;
  // Every concept_scores/*.jsonl rating, in file order per type.
  absl::StatusOr<std::vector<RatingRecord>> LoadRatings() const;
  // The ratings as [0, 1] scores (later lines win).
  absl::StatusOr<ConceptScoreTable> LoadScoreTable() const;
  // The same as a list: texts normalized, each pair once with its last
  // rating, in the order pairs first appear.
  absl::StatusOr<std::vector<RatedComponentScore>> LoadRatedScores() const;

 private:
  std::string data_dir_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_DATASET_LOADER_H_
