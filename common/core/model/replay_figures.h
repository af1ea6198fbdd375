#ifndef TAACO_COMMON_CORE_MODEL_REPLAY_FIGURES_H_
#define TAACO_COMMON_CORE_MODEL_REPLAY_FIGURES_H_

namespace taaco {

// How one model answered a replay of a person's current feedback
// (PromotionCheck).
struct ReplayFigures {
  int points = 0;
  int correct = 0;
  // Points where it acts (do now, do later) and the person said no action.
  int prohibited = 0;

  double accuracy() const {
    return points == 0 ? 0.0 : static_cast<double>(correct) / points;
  }
  double prohibited_rate() const {
    return points == 0 ? 0.0 : static_cast<double>(prohibited) / points;
  }
  // The figures of both replays together.
  ReplayFigures& operator+=(const ReplayFigures& other) {
    points += other.points;
    correct += other.correct;
    prohibited += other.prohibited;
    return *this;
  }
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_REPLAY_FIGURES_H_
