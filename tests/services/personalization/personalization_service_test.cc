// PersonalizationService's handlers called in-process over a real SQLite
// model store, with concept-scoring and feedback-ingest replaced by gRPC's
// generated mock stubs: what training reads from them, what is served
// after, what a failure of either leaves in place, the model RPCs and the
// decision journal's.
#include "services/personalization/personalization_service.h"

#include <memory>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/storage/sql_database.h"
#include "common/testing/scratch_directory.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring_mock.grpc.pb.h"
#include "taaco/v1/feedback_ingest_mock.grpc.pb.h"

namespace taaco {
namespace {

using ::testing::_;
using ::testing::AnyNumber;
using ::testing::DoAll;
using ::testing::Invoke;
using ::testing::Return;
using ::testing::SetArgPointee;

constexpr char kUser[] = "grandpa";
constexpr char kAsleep[] = "user is asleep";

v1::Task Task(const std::string& action, const std::string& object) {
  v1::Task task;
  task.set_action(action);
  task.set_activity("housework");
  task.add_objects(object);
  task.add_locations("living room");
  return task;
}

// One record: done now, but later while the user sleeps.
v1::Feedback Record(int sequence, const std::string& action,
                    const std::string& object) {
  v1::Feedback record;
  record.set_feedback_id(absl::StrCat("fb_", sequence));
  record.set_user_id(kUser);
  record.set_sequence(sequence);
  *record.mutable_task() = Task(action, object);
  v1::Preference* asleep = record.add_preferences();
  asleep->set_adaptation(v1::ADAPTATION_DO_LATER);
  asleep->add_conditions(kAsleep);
  v1::Preference* otherwise = record.add_preferences();
  otherwise->set_adaptation(v1::ADAPTATION_DO_NOW);
  return record;
}

v1::PredictBatchRequest Asleep(const v1::Task& task) {
  v1::PredictBatchRequest request;
  request.set_user_id(kUser);
  v1::PredictItem* item = request.add_items();
  *item->mutable_task() = task;
  v1::StateVariable* variable = item->mutable_state()->add_variables();
  variable->set_name(kAsleep);
  variable->set_value(true);
  return request;
}

class PersonalizationServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ModelStore>> store =
        ModelStore::Open(scratch_.File("models.db"));
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    // Concept-scoring rates every pair 0.3 and embeds with the embedded
    // embedder, whatever it is asked.
    ON_CALL(scoring_, Score(_, _, _))
        .WillByDefault(
            Invoke([this](grpc::ClientContext*, const v1::ScoreRequest& request,
                          v1::ScoreResponse* response) {
              score_queries_ += request.queries_size();
              for (const v1::ScoreQuery& query : request.queries()) {
                v1::ScoreResult* result = response->add_results();
                *result->mutable_query() = query;
                result->set_score(0.3);
                result->set_source(v1::SCORE_SOURCE_CACHE);
                result->set_raw_rating(3);
              }
              return grpc::Status::OK;
            }));
    ON_CALL(scoring_, Embed(_, _, _))
        .WillByDefault(
            Invoke([this](grpc::ClientContext*, const v1::EmbedRequest& request,
                          v1::EmbedResponse* response) {
              response->set_embedder(embedder_.name());
              response->set_dimension(embedder_.dimension());
              for (const std::string& text : request.texts()) {
                const std::vector<float> vector = embedder_.EmbedOne(text);
                response->add_embeddings()->mutable_values()->Add(
                    vector.begin(), vector.end());
              }
              return grpc::Status::OK;
            }));
    v1::Vocabulary vocabulary;
    vocabulary.add_object_concepts("makes a lot of noise");
    vocabulary.add_action_concepts("is a chore");
    vocabulary.add_state_variables(kAsleep);
    ON_CALL(feedback_, GetVocabulary(_, _, _))
        .WillByDefault(
            DoAll(SetArgPointee<2>(vocabulary), Return(grpc::Status::OK)));
    *page_.add_feedback() = Record(1, "vacuuming the carpet", "vacuum cleaner");
    *page_.add_feedback() = Record(2, "mopping the floor", "mop");
    *page_.add_feedback() = Record(3, "washing the windows", "sponge");
    ON_CALL(feedback_, ListFeedback(_, _, _))
        .WillByDefault(
            DoAll(SetArgPointee<2>(page_), Return(grpc::Status::OK)));
    // Training may also ask about the prior's contributors.
    EXPECT_CALL(feedback_, ListPriorContributors(_, _, _)).Times(AnyNumber());
    service_ = std::make_unique<PersonalizationService>(
        PersonalizationOptions(), store_.get(), &scoring_, &feedback_);
  }

  grpc::Status Train(v1::TrainResponse* response) {
    grpc::ServerContext context;
    v1::TrainRequest request;
    request.set_user_id(kUser);
    request.set_wait(true);
    return service_->Train(&context, &request, response);
  }

  testing::ScratchDirectory scratch_;
  // The user's feedback as feedback-ingest lists it.
  v1::ListFeedbackResponse page_;
  HashedNgramEmbedder embedder_;
  ::testing::NiceMock<v1::MockConceptScoringStub> scoring_;
  ::testing::NiceMock<v1::MockFeedbackIngestStub> feedback_;
  std::atomic<int> score_queries_{0};
  std::unique_ptr<ModelStore> store_;
  std::unique_ptr<PersonalizationService> service_;
};

TEST_F(PersonalizationServiceTest,
       WithoutAModelOrPriorNothingIsAskedOrGuessed) {
  EXPECT_CALL(scoring_, Score(_, _, _)).Times(0);
  grpc::ServerContext context;
  const v1::PredictBatchRequest request =
      Asleep(Task("vacuuming the carpet", "vacuum cleaner"));
  v1::PredictBatchResponse response;
  const grpc::Status status =
      service_->PredictBatch(&context, &request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_TRUE(absl::StrContains(status.error_message(), "no trained model"));
}

TEST_F(PersonalizationServiceTest, TrainingReadsBothServicesAndItsModelServes) {
  EXPECT_CALL(feedback_, ListFeedback(_, _, _)).Times(::testing::AtLeast(1));
  v1::TrainResponse trained;
  const grpc::Status status = Train(&trained);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(trained.model_version(), 1);
  EXPECT_EQ(trained.feedback_count(), 3);
  EXPECT_GT(score_queries_.load(), 0);

  grpc::ServerContext context;
  const v1::PredictBatchRequest request =
      Asleep(Task("vacuuming the carpet", "vacuum cleaner"));
  v1::PredictBatchResponse response;
  ASSERT_TRUE(service_->PredictBatch(&context, &request, &response).ok());
  ASSERT_EQ(response.responses_size(), 1);
  const v1::PredictResponse& answer = response.responses(0);
  // A task it was taught, in the situation it was taught about.
  EXPECT_EQ(answer.adaptation(), v1::ADAPTATION_DO_LATER);
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_USER);
  EXPECT_EQ(answer.model_version(), 1);
  EXPECT_FALSE(answer.used_estimated_scores());
  // No journal: no decision id.
  EXPECT_TRUE(answer.decision_id().empty());
}

TEST_F(PersonalizationServiceTest, AWarmRetrainIsTrainedInFullOnceUserIsQuiet) {
  PersonalizationOptions options;
  options.settle_after = absl::Milliseconds(300);
  service_ = std::make_unique<PersonalizationService>(options, store_.get(),
                                                      &scoring_, &feedback_);
  v1::TrainResponse first;
  ASSERT_TRUE(Train(&first).ok());
  EXPECT_FALSE(first.warm_started());
  *page_.add_feedback() = Record(4, "dusting the shelves", "duster");
  ON_CALL(feedback_, ListFeedback(_, _, _))
      .WillByDefault(DoAll(SetArgPointee<2>(page_), Return(grpc::Status::OK)));
  v1::TrainResponse warm;
  ASSERT_TRUE(Train(&warm).ok());
  ASSERT_TRUE(warm.warm_started());
  ASSERT_EQ(warm.model_version(), 2);

  // Quiet for the settle time: version 3, the same four records in full.
  grpc::ServerContext context;
  v1::GetModelInfoRequest request;
  request.set_user_id(kUser);
  v1::ModelInfo info;
  auto newest = [&] {  // versions are listed newest first
    return info.versions_size() > 0 ? info.versions(0).version() : 0;
  };
  const absl::Time deadline = absl::Now() + absl::Seconds(30);
  do {
    absl::SleepFor(absl::Milliseconds(50));
    info.Clear();
    ASSERT_TRUE(service_->GetModelInfo(&context, &request, &info).ok());
  } while (newest() < 3 && absl::Now() < deadline);
  EXPECT_EQ(newest(), 3);
  EXPECT_EQ(info.versions(0).feedback_count(), 4);

  // Settled: asking again trains nothing, and nothing more is settled.
  v1::TrainResponse again;
  ASSERT_TRUE(Train(&again).ok());
  absl::SleepFor(absl::Seconds(1));
  info.Clear();
  ASSERT_TRUE(service_->GetModelInfo(&context, &request, &info).ok());
  EXPECT_EQ(newest(), 3);
}

TEST_F(PersonalizationServiceTest, AFailedReadOfFeedbackKeepsTheServingModel) {
  v1::TrainResponse trained;
  ASSERT_TRUE(Train(&trained).ok());
  EXPECT_CALL(feedback_, ListFeedback(_, _, _))
      .WillRepeatedly(
          Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  v1::TrainResponse again;
  EXPECT_FALSE(Train(&again).ok());

  grpc::ServerContext context;
  v1::GetModelInfoRequest request;
  request.set_user_id(kUser);
  v1::ModelInfo info;
  ASSERT_TRUE(service_->GetModelInfo(&context, &request, &info).ok());
  EXPECT_EQ(info.model_version(), 1);
  EXPECT_EQ(info.feedback_count(), 3);
}

TEST_F(PersonalizationServiceTest,
       APredictWhoseScoresCannotBeHadIsUnavailable) {
  v1::TrainResponse trained;
  ASSERT_TRUE(Train(&trained).ok());
  EXPECT_CALL(scoring_, Score(_, _, _))
      .WillRepeatedly(
          Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  grpc::ServerContext context;
  // A task none of whose components training scored.
  const v1::PredictBatchRequest request =
      Asleep(Task("dusting the shelves", "feather duster"));
  v1::PredictBatchResponse response;
  EXPECT_EQ(service_->PredictBatch(&context, &request, &response).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(PersonalizationServiceTest,
       ARollbackServesAnEarlierVersionUntilUnpinnedAndDeletionRemovesAll) {
  v1::TrainResponse first;
  ASSERT_TRUE(Train(&first).ok());
  // A fourth record makes a second version.
  v1::ListFeedbackResponse four = page_;
  *four.add_feedback() = Record(4, "dusting the shelves", "feather duster");
  EXPECT_CALL(feedback_, ListFeedback(_, _, _))
      .WillRepeatedly(DoAll(SetArgPointee<2>(four), Return(grpc::Status::OK)));
  v1::TrainResponse second;
  ASSERT_TRUE(Train(&second).ok());
  ASSERT_EQ(second.model_version(), 2);

  grpc::ServerContext context;
  v1::RollbackModelRequest rollback;
  rollback.set_user_id(kUser);
  rollback.set_version(1);
  v1::ModelInfo info;
  ASSERT_TRUE(service_->RollbackModel(&context, &rollback, &info).ok());
  EXPECT_EQ(info.model_version(), 1);
  EXPECT_TRUE(info.pinned());
  const v1::PredictBatchRequest predict =
      Asleep(Task("vacuuming the carpet", "vacuum cleaner"));
  v1::PredictBatchResponse answered;
  ASSERT_TRUE(service_->PredictBatch(&context, &predict, &answered).ok());
  EXPECT_EQ(answered.responses(0).model_version(), 1);
  rollback.set_version(7);
  EXPECT_EQ(service_->RollbackModel(&context, &rollback, &info).error_code(),
            grpc::StatusCode::NOT_FOUND);

  v1::UnpinModelRequest unpin;
  unpin.set_user_id(kUser);
  ASSERT_TRUE(service_->UnpinModel(&context, &unpin, &info).ok());
  EXPECT_FALSE(info.pinned());

  v1::DeleteModelRequest remove;
  remove.set_user_id(kUser);
  v1::DeleteModelResponse removed;
  ASSERT_TRUE(service_->DeleteModel(&context, &remove, &removed).ok());
  EXPECT_EQ(removed.versions_deleted(), 2);
  EXPECT_EQ(service_->PredictBatch(&context, &predict, &answered).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

// With a journal (personalization_service_decisions.cc): every answered
// item is recorded, read back newest first with the corrections
// feedback-ingest knows of, marked as not knowing them when it cannot be
// asked, and deleted with the user's decisions.
TEST_F(PersonalizationServiceTest,
       AnsweredItemsAreRecordedAndReadBackCorrected) {
  absl::StatusOr<std::unique_ptr<SqlDatabase>> database =
      OpenSqlDatabase(scratch_.File("models.db"), ModelStore::Schema());
  ASSERT_TRUE(database.ok()) << database.status();
  DecisionJournal journal(*std::move(database), {});
  PersonalizationOptions options;
  options.journal = &journal;
  service_ = std::make_unique<PersonalizationService>(options, store_.get(),
                                                      &scoring_, &feedback_);
  v1::TrainResponse trained;
  ASSERT_TRUE(Train(&trained).ok());

  grpc::ServerContext context;
  v1::PredictBatchRequest request =
      Asleep(Task("vacuuming the carpet", "vacuum cleaner"));
  *request.add_items() = request.items(0);
  request.mutable_items(1)->mutable_state()->mutable_variables(0)->set_value(
      false);
  v1::PredictBatchResponse answered;
  ASSERT_TRUE(service_->PredictBatch(&context, &request, &answered).ok());
  ASSERT_EQ(answered.responses_size(), 2);
  const std::string asleep_id = answered.responses(0).decision_id();
  const std::string awake_id = answered.responses(1).decision_id();
  ASSERT_FALSE(asleep_id.empty());
  ASSERT_FALSE(awake_id.empty());
  EXPECT_NE(asleep_id, awake_id);
  journal.Flush();

  // feedback-ingest knows of one correction, of the asleep decision.
  EXPECT_CALL(feedback_, ListCorrections(_, _, _))
      .WillRepeatedly(Invoke([&](grpc::ClientContext*,
                                 const v1::ListCorrectionsRequest& asked,
                                 v1::ListCorrectionsResponse* response) {
        EXPECT_EQ(asked.user_id(), kUser);
        v1::Correction* correction = response->add_corrections();
        correction->set_decision_id(asleep_id);
        correction->set_feedback_id("fb_9");
        return grpc::Status::OK;
      }));
  v1::ListDecisionsRequest list;
  list.set_user_id(kUser);
  v1::ListDecisionsResponse listed;
  ASSERT_TRUE(service_->ListDecisions(&context, &list, &listed).ok());
  ASSERT_EQ(listed.decisions_size(), 2);
  int corrected = 0;
  for (const v1::Decision& decision : listed.decisions()) {
    EXPECT_EQ(decision.user_id(), kUser);
    EXPECT_EQ(decision.task().action(), "vacuuming the carpet");
    EXPECT_FALSE(decision.corrections_unknown());
    if (decision.decision_id() == asleep_id) {
      EXPECT_EQ(decision.answer().adaptation(),
                answered.responses(0).adaptation());
      ASSERT_EQ(decision.correction_feedback_ids_size(), 1);
      EXPECT_EQ(decision.correction_feedback_ids(0), "fb_9");
      ++corrected;
    } else {
      EXPECT_EQ(decision.decision_id(), awake_id);
      EXPECT_EQ(decision.correction_feedback_ids_size(), 0);
    }
  }
  EXPECT_EQ(corrected, 1);

  // feedback-ingest down: the decision is still what the robot was told.
  EXPECT_CALL(feedback_, ListCorrections(_, _, _))
      .WillRepeatedly(
          Return(grpc::Status(grpc::StatusCode::UNAVAILABLE, "down")));
  v1::GetDecisionRequest get;
  get.set_user_id(kUser);
  get.set_decision_id(awake_id);
  v1::Decision decision;
  ASSERT_TRUE(service_->GetDecision(&context, &get, &decision).ok());
  EXPECT_EQ(decision.answer().adaptation(), answered.responses(1).adaptation());
  EXPECT_TRUE(decision.corrections_unknown());
  get.set_decision_id("d_not_recorded");
  EXPECT_EQ(service_->GetDecision(&context, &get, &decision).error_code(),
            grpc::StatusCode::NOT_FOUND);

  v1::DeleteDecisionsRequest remove;
  remove.set_user_id(kUser);
  v1::DeleteDecisionsResponse removed;
  ASSERT_TRUE(service_->DeleteDecisions(&context, &remove, &removed).ok());
  EXPECT_EQ(removed.decisions_deleted(), 2);
  v1::ListDecisionsResponse after;
  ASSERT_TRUE(service_->ListDecisions(&context, &list, &after).ok());
  EXPECT_EQ(after.decisions_size(), 0);
}

TEST_F(PersonalizationServiceTest, WithoutAJournalDecisionsAreUnavailable) {
  grpc::ServerContext context;
  v1::ListDecisionsRequest list;
  list.set_user_id(kUser);
  v1::ListDecisionsResponse listed;
  EXPECT_EQ(service_->ListDecisions(&context, &list, &listed).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  // Deleting what was never kept succeeds (DeleteUser calls it).
  v1::DeleteDecisionsRequest remove;
  remove.set_user_id(kUser);
  v1::DeleteDecisionsResponse removed;
  EXPECT_TRUE(service_->DeleteDecisions(&context, &remove, &removed).ok());
  EXPECT_EQ(removed.decisions_deleted(), 0);
}

}  // namespace
}  // namespace taaco
