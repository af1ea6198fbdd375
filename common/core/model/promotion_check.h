#ifndef TAACO_COMMON_CORE_MODEL_PROMOTION_CHECK_H_
#define TAACO_COMMON_CORE_MODEL_PROMOTION_CHECK_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/core/domain/concept_score_table.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/replay_figures.h"
#include "common/core/model/served_model.h"

namespace taaco {

// Whether a newly trained model (the candidate) may serve in place of the
// baseline (the serving version, or the prior a new user is answered
// from). Both replay the person's current feedback — each task's latest
// preferences, in complete world states drawn from a fixed seed as
// taaco-eval draws its test states — and the candidate is promoted only if
//  (a) it makes no new prohibited error: nowhere does it act (do now, do
//      later) where the person said no action and the baseline did not;
//  (b) its replay accuracy is at most `tolerance` below the baseline's.
// A person changing their mind changes what the replay expects, so the
// baseline is judged by the new preferences too.
class PromotionCheck {
 public:
  // The seed the replay's complete states are drawn from (taaco-eval's).
  static constexpr uint64_t kReplayStateSeed = 20240;
  static constexpr double kDefaultTolerance = 0.02;

  struct Verdict {
    bool promote = true;
    std::string reason;  // why not, in words; empty if promoted
    ReplayFigures candidate;
    ReplayFigures baseline;
    int new_prohibited = 0;
  };

  // The replay: each task's latest feedback (by its normalized task), one
  // complete state per training datapoint.
  static absl::StatusOr<std::vector<Datapoint>> ReplayPoints(
      const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary);

  // The concept scores `model` needs for `points`.
  static std::vector<ConceptPair> RequiredScores(
      const ServedModel& model, const std::vector<Datapoint>& points);

  // How `model` answers `points`, whose states are in `vocabulary` (seen
  // by variable name where the model's differs).
  static absl::StatusOr<ReplayFigures> Replay(
      const ServedModel& model, const std::vector<Datapoint>& points,
      const Vocabulary& vocabulary, const ConceptScoreTable& scores);

  // `points` are in `vocabulary` (the candidate's); a baseline with another
  // vocabulary sees each state by variable name (unknown where it has a
  // variable the person does not). `scores` must cover both models'
  // RequiredScores. No baseline: promoted.
  static absl::StatusOr<Verdict> Decide(const ServedModel& candidate,
                                        const ServedModel* baseline,
                                        const std::vector<Datapoint>& points,
                                        const ConceptScoreTable& scores,
                                        double tolerance);
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_PROMOTION_CHECK_H_
