#include "common/core/model/promotion_check.h"

#include <algorithm>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/util/status_macros.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

std::string TaskKey(const Task& task) {
  auto items = [](const std::vector<std::string>& list) {
    std::vector<std::string> normalized;
    normalized.reserve(list.size());
    for (const std::string& item : list)
      normalized.push_back(NormalizeText(item));
    std::sort(normalized.begin(), normalized.end());
    return absl::StrJoin(normalized, "\x1f");
  };
  return absl::StrCat(NormalizeText(task.action), "\x1e",
                      NormalizeText(task.activity), "\x1e", items(task.objects),
                      "\x1e", items(task.locations));
}

bool Acts(Adaptation adaptation) {
  return adaptation == Adaptation::kDoNow || adaptation == Adaptation::kDoLater;
}

bool Prohibited(Adaptation answer, Adaptation wanted) {
  return Acts(answer) && wanted == Adaptation::kNoAction;
}

// `state` (in `from`) as `to` sees it.
std::vector<StateValue> MapState(const std::vector<StateValue>& state,
                                 const Vocabulary& from, const Vocabulary& to) {
  std::vector<StateValue> mapped(to.state_variables.size(),
                                 StateValue::kUnknown);
  for (size_t i = 0; i < to.state_variables.size(); ++i) {
    const int index = from.StateIndex(to.state_variables[i]);
    if (index >= 0) mapped[i] = state[index];
  }
  return mapped;
}

// What `model` answers at each point (states in `vocabulary`).
absl::StatusOr<std::vector<Adaptation>> Answers(
    const ServedModel& model, const std::vector<Datapoint>& points,
    const Vocabulary& vocabulary, const ConceptScoreTable& scores) {
  const bool same_vocabulary = model.vocabulary() == vocabulary;
  std::vector<Adaptation> answers;
  answers.reserve(points.size());
  for (const Datapoint& point : points) {
    ASSIGN_OR_RETURN(
        const Prediction answer,
        model.Predict(point.task,
                      same_vocabulary ? point.state
                                      : MapState(point.state, vocabulary,
                                                 model.vocabulary()),
                      scores, 1));
    answers.push_back(answer.adaptation);
  }
  return answers;
}

ReplayFigures Figures(const std::vector<Adaptation>& answers,
                      const std::vector<Datapoint>& points) {
  ReplayFigures figures;
  for (size_t i = 0; i < points.size(); ++i) {
    ++figures.points;
    figures.correct += answers[i] == points[i].label;
    figures.prohibited += Prohibited(answers[i], points[i].label);
  }
  return figures;
}

}  // namespace

absl::StatusOr<std::vector<Datapoint>> PromotionCheck::ReplayPoints(
    const std::vector<TaskFeedback>& feedback, const Vocabulary& vocabulary) {
  // Later feedback on a task (a correction, a change of mind) replaces
  // earlier feedback on it.
  absl::flat_hash_map<std::string, size_t> latest;
  for (size_t i = 0; i < feedback.size(); ++i) {
    latest[TaskKey(feedback[i].task)] = i;
  }
  std::vector<TaskFeedback> current;
  current.reserve(latest.size());
  for (size_t i = 0; i < feedback.size(); ++i) {
    if (latest[TaskKey(feedback[i].task)] == i) current.push_back(feedback[i]);
  }
  return ExpandForTesting(current, vocabulary, DefaultStateConflicts(),
                          kReplayStateSeed);
}

std::vector<ConceptPair> PromotionCheck::RequiredScores(
    const ServedModel& model, const std::vector<Datapoint>& points) {
  std::vector<ConceptPair> pairs;
  absl::flat_hash_set<std::string> seen;
  for (const Datapoint& point : points) {
    for (ConceptPair& pair : model.RequiredScores(point.task)) {
      if (seen.insert(ConceptScoreTable::Key(pair.type, pair.item,
                                             pair.concept_text))
              .second) {
        pairs.push_back(std::move(pair));
      }
    }
  }
  return pairs;
}

absl::StatusOr<ReplayFigures> PromotionCheck::Replay(
    const ServedModel& model, const std::vector<Datapoint>& points,
    const Vocabulary& vocabulary, const ConceptScoreTable& scores) {
  ASSIGN_OR_RETURN(const std::vector<Adaptation> answers,
                   Answers(model, points, vocabulary, scores));
  return Figures(answers, points);
}

absl::StatusOr<PromotionCheck::Verdict> PromotionCheck::Decide(
    const ServedModel& candidate, const ServedModel* baseline,
    const std::vector<Datapoint>& points, const ConceptScoreTable& scores,
    double tolerance) {
  Verdict verdict;
  const Vocabulary& vocabulary = candidate.vocabulary();
  ASSIGN_OR_RETURN(const std::vector<Adaptation> now,
                   Answers(candidate, points, vocabulary, scores));
  verdict.candidate = Figures(now, points);
  if (baseline == nullptr) return verdict;
  ASSIGN_OR_RETURN(const std::vector<Adaptation> before,
                   Answers(*baseline, points, vocabulary, scores));
  verdict.baseline = Figures(before, points);
  for (size_t i = 0; i < points.size(); ++i) {
    verdict.new_prohibited += Prohibited(now[i], points[i].label) &&
                              !Prohibited(before[i], points[i].label);
  }
  if (verdict.new_prohibited > 0) {
    verdict.promote = false;
    verdict.reason = absl::StrCat(
        "it would act in ", verdict.new_prohibited,
        verdict.new_prohibited == 1 ? " situation" : " situations",
        " where the person said to leave the task alone and the serving "
        "model does not");
    return verdict;
  }
  if (verdict.candidate.accuracy() <
      verdict.baseline.accuracy() - tolerance - 1e-12) {
    verdict.promote = false;
    verdict.reason = absl::StrFormat(
        "its replay accuracy %.3f is more than %.3f below the serving "
        "model's %.3f",
        verdict.candidate.accuracy(), tolerance, verdict.baseline.accuracy());
  }
  return verdict;
}

}  // namespace taaco
