// PlanFeedbackJob without a database: numbering, retries and reused ids,
// vocabulary changes carried from job to job, and jobs that fail alone.
#include "services/feedback_ingest/feedback_batch_plan.h"

#include <functional>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/api/limits.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

constexpr int64_t kNow = 1'700'000'000'000;

Vocabulary Factory() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "can easily hurt someone"};
  vocabulary.state_variables = {"user is asleep"};
  return vocabulary;
}

// A user the batch read with the factory vocabulary and `stored` records.
BatchUserState NewUser(int64_t stored = 0) {
  BatchUserState user;
  user.vocabulary = Factory();
  user.has_own_vocabulary = false;
  user.stored_last_sequence = stored;
  user.last_sequence = stored;
  return user;
}

v1::SubmitFeedbackRequest Submission(const std::string& request_id,
                                     v1::Adaptation adaptation) {
  v1::SubmitFeedbackRequest request;
  request.set_user_id("u1");
  request.set_client_request_id(request_id);
  v1::Task* task = request.mutable_task();
  task->set_action("sharpening the knife");
  task->set_activity("cooking");
  task->add_objects("knife");
  task->add_locations("kitchen");
  v1::Preference* preference = request.add_preferences();
  preference->set_adaptation(adaptation);
  v1::ConceptRef* why = preference->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component("knife");
  why->set_concept_text("can easily hurt someone");
  return request;
}

FeedbackWriteJob Job(std::vector<v1::SubmitFeedbackRequest> submissions) {
  FeedbackWriteJob job;
  job.user_id = "u1";
  job.submissions = std::move(submissions);
  return job;
}

// Feedback ids fb1, fb2, ... in the order they are asked for.
class Ids {
 public:
  std::string operator()() { return absl::StrCat("fb", ++issued_); }

 private:
  int issued_ = 0;
};

TEST(FeedbackBatchPlanTest, NewFeedbackIsNumberedAfterWhatIsStored) {
  BatchUserState user = NewUser(/*stored=*/4);
  Ids ids;
  FeedbackWriteJob job = Job({Submission("r1", v1::ADAPTATION_NO_ACTION),
                              Submission("r2", v1::ADAPTATION_REMIND)});
  job.decision_id = "d_7";
  const JobPlan plan = PlanFeedbackJob(job, user, kNow, std::ref(ids));
  ASSERT_TRUE(plan.refused.ok()) << plan.refused;
  ASSERT_EQ(plan.records.size(), 2u);
  EXPECT_EQ(plan.records[0].sequence(), 5);
  EXPECT_EQ(plan.records[1].sequence(), 6);
  EXPECT_EQ(plan.records[0].feedback_id(), "fb1");
  EXPECT_EQ(plan.records[1].decision_id(), "d_7");
  EXPECT_EQ(plan.records[0].received_at().seconds(), kNow / 1000);
  EXPECT_TRUE(plan.bump_retrain);
  ASSERT_EQ(plan.result.submissions.size(), 2u);
  EXPECT_FALSE(plan.result.submissions[1].duplicate);
  // The user's first change makes the factory vocabulary their own.
  EXPECT_EQ(user.last_sequence, 6);
  EXPECT_EQ(user.stored_last_sequence, 4);
  EXPECT_TRUE(user.vocabulary_changed);
  EXPECT_TRUE(user.has_own_vocabulary);
}

TEST(FeedbackBatchPlanTest, ARetryIsTheStoredRecordAndChangesNothing) {
  BatchUserState user = NewUser();
  Ids ids;
  const JobPlan first =
      PlanFeedbackJob(Job({Submission("r1", v1::ADAPTATION_DO_LATER)}), user,
                      kNow, std::ref(ids));
  ASSERT_TRUE(first.refused.ok());
  // The same body again, later in the batch and within one job.
  const JobPlan retry =
      PlanFeedbackJob(Job({Submission("r1", v1::ADAPTATION_DO_LATER),
                           Submission("r1", v1::ADAPTATION_DO_LATER)}),
                      user, kNow, std::ref(ids));
  ASSERT_TRUE(retry.refused.ok()) << retry.refused;
  EXPECT_TRUE(retry.records.empty());
  EXPECT_FALSE(retry.bump_retrain);
  ASSERT_EQ(retry.result.submissions.size(), 2u);
  for (const StoredSubmission& submission : retry.result.submissions) {
    EXPECT_TRUE(submission.duplicate);
    EXPECT_EQ(submission.feedback_id, "fb1");
    EXPECT_EQ(submission.sequence, 1);
  }
  EXPECT_EQ(user.last_sequence, 1);
}

TEST(FeedbackBatchPlanTest, AReusedIdWithAnotherBodyFailsTheJobAlone) {
  BatchUserState user = NewUser(/*stored=*/1);
  StoredSubmission stored{"fb_old", 1, true, ""};
  v1::Feedback old_record;
  *old_record.mutable_task() = Submission("r1", v1::ADAPTATION_DO_NOW).task();
  stored.content = SubmissionContent(old_record);
  user.requests["r1"] = stored;
  Ids ids;
  const JobPlan plan =
      PlanFeedbackJob(Job({Submission("r2", v1::ADAPTATION_DO_NOW),
                           Submission("r1", v1::ADAPTATION_NO_ACTION)}),
                      user, kNow, std::ref(ids));
  EXPECT_EQ(plan.refused.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_TRUE(absl::StrContains(plan.refused.message(), "\"r1\""))
      << plan.refused;
  EXPECT_TRUE(absl::StrContains(plan.refused.message(), "fb_old"));
  // Nothing of the job is planned, and the user is as the batch read it.
  EXPECT_TRUE(plan.records.empty());
  EXPECT_EQ(user.last_sequence, 1);
  EXPECT_FALSE(user.vocabulary_changed);
  EXPECT_FALSE(user.requests.contains("r2"));
}

TEST(FeedbackBatchPlanTest, AnInvalidSubmissionFailsItsJobAndNotTheNext) {
  BatchUserState user = NewUser();
  Ids ids;
  v1::SubmitFeedbackRequest invalid = Submission("r1", v1::ADAPTATION_DO_NOW);
  invalid.mutable_preferences(0)->add_conditions("the moon is full");
  const JobPlan refused =
      PlanFeedbackJob(Job({Submission("r0", v1::ADAPTATION_DO_NOW), invalid}),
                      user, kNow, std::ref(ids));
  EXPECT_EQ(refused.refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(
      absl::StartsWith(refused.refused.message(), "preferences[0].conditions"))
      << refused.refused;
  EXPECT_EQ(user.last_sequence, 0);
  const JobPlan next =
      PlanFeedbackJob(Job({Submission("r2", v1::ADAPTATION_DO_NOW)}), user,
                      kNow, std::ref(ids));
  ASSERT_TRUE(next.refused.ok()) << next.refused;
  EXPECT_EQ(next.records[0].sequence(), 1);
}

TEST(FeedbackBatchPlanTest, ConceptsAddedByOneJobAreKnownToTheNext) {
  BatchUserState user = NewUser();
  user.has_own_vocabulary = true;
  Ids ids;
  FeedbackWriteJob add;
  add.user_id = "u1";
  v1::ConceptDefinition definition;
  definition.set_component_type(v1::COMPONENT_TYPE_OBJECT);
  definition.set_concept_text("is sharp");
  add.add_concepts.push_back(definition);
  const JobPlan added = PlanFeedbackJob(add, user, kNow, std::ref(ids));
  ASSERT_TRUE(added.refused.ok()) << added.refused;
  EXPECT_TRUE(added.bump_retrain);
  EXPECT_TRUE(added.records.empty());
  EXPECT_TRUE(user.vocabulary_changed);
  EXPECT_EQ(added.result.vocabulary.TotalConcepts(), 2);

  v1::SubmitFeedbackRequest uses_it = Submission("r1", v1::ADAPTATION_DO_NOW);
  uses_it.mutable_preferences(0)->mutable_explanations(0)->set_concept_text(
      "is sharp");
  const JobPlan used =
      PlanFeedbackJob(Job({uses_it}), user, kNow, std::ref(ids));
  EXPECT_TRUE(used.refused.ok()) << used.refused;
}

TEST(FeedbackBatchPlanTest, AdditionsBeyondTheVocabularysLimitsAreRefused) {
  BatchUserState user = NewUser();
  Ids ids;
  FeedbackWriteJob add;
  add.user_id = "u1";
  for (int i = 0; i < limits::kConceptsPerVocabulary; ++i) {
    v1::ConceptDefinition definition;
    definition.set_component_type(v1::COMPONENT_TYPE_OBJECT);
    definition.set_concept_text(absl::StrCat("concept ", i));
    add.add_concepts.push_back(definition);
  }
  const JobPlan plan = PlanFeedbackJob(add, user, kNow, std::ref(ids));
  EXPECT_EQ(plan.refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(plan.refused.message(), "definition: "))
      << plan.refused;
  EXPECT_EQ(user.vocabulary.TotalConcepts(), 1);
  EXPECT_FALSE(user.vocabulary_changed);
}

TEST(FeedbackBatchPlanTest, AnUnreadableUsersJobsFailWithItsDataLoss) {
  BatchUserState user = NewUser();
  user.readable = absl::DataLossError("vocabulary of a user does not parse");
  Ids ids;
  const JobPlan plan =
      PlanFeedbackJob(Job({Submission("r1", v1::ADAPTATION_DO_NOW)}), user,
                      kNow, std::ref(ids));
  EXPECT_EQ(plan.refused.code(), absl::StatusCode::kDataLoss);
  EXPECT_TRUE(plan.records.empty());
}

}  // namespace
}  // namespace taaco
