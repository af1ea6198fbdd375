#ifndef TAACO_COMMON_CORE_DOMAIN_CONCEPT_SCORE_TABLE_H_
#define TAACO_COMMON_CORE_DOMAIN_CONCEPT_SCORE_TABLE_H_

#include <optional>
#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "common/core/domain/task_types.h"

namespace taaco {

// One rated (component, concept) pair, as a list of ratings holds it.
struct RatedComponentScore {
  ComponentType type = ComponentType::kAction;
  std::string component;     // normalized
  std::string concept_text;  // normalized
  double score = 0;          // in [0, 1]
};

// Concept scores in [0, 1] keyed by (type, normalized item, normalized
// concept): what the commonsense step answered for each pair.
class ConceptScoreTable {
 public:
  // Rescales a 1-10 rating linearly to [0, 1].
  static double RatingToScore(int rating) { return (rating - 1) / 9.0; }

  // Sets (or replaces) one score.
  void Set(ComponentType type, absl::string_view item,
           absl::string_view concept_text, double score);

  // The score, or nullopt if the pair was never scored.
  std::optional<double> Find(ComponentType type, absl::string_view item,
                             absl::string_view concept_text) const;

  size_t size() const { return scores_.size(); }

  // A pair's identity: equal for texts that differ only in case and
  // spacing.
  static std::string Key(ComponentType type, absl::string_view item,
                         absl::string_view concept_text);

 private:
  absl::flat_hash_map<std::string, double> scores_;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_DOMAIN_CONCEPT_SCORE_TABLE_H_
