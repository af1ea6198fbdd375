#ifndef TAACO_TOOLS_EVAL_SCORE_CALIBRATION_H_
#define TAACO_TOOLS_EVAL_SCORE_CALIBRATION_H_

#include <vector>

#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/text/hashed_ngram_embedder.h"

namespace taaco {

// taaco_plus's per-user commonsense calibration, from training feedback
// only: every pair the user named (as an explanation, for or against)
// scores 1, and each other component of the training and test tasks whose
// embedding's cosine with a named item of the same type is at least
// `similarity_threshold` moves toward 1 for that concept by its similarity
// to the most similar such item: score + s (1 - score). Each (component,
// concept) moves at most once, however often its item or similar ones were
// named. Pairs missing from `base` stay missing.
ConceptScoreTable CalibrateScores(const ConceptScoreTable& base,
                                  const std::vector<TaskFeedback>& training,
                                  const std::vector<TaskFeedback>& test,
                                  double similarity_threshold,
                                  const HashedNgramEmbedder& embedder);

}  // namespace taaco

#endif  // TAACO_TOOLS_EVAL_SCORE_CALIBRATION_H_
