// The population prior through the three real binaries: consent recorded
// by feedback-ingest decides whose feedback the prior reads (seen through
// the state variables only a contributor's vocabulary has), revoking takes
// a user out, a user without a model is answered by the prior and switches
// to their own model at their first training, which starts from the
// prior; later trainings continue warm until feedback is deleted.
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/testing/scratch_directory.h"
#include "gtest/gtest.h"
#include "services/personalization/model_store.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::In;
using ::taaco::testing::TaacoStack;
using ::taaco::testing::TrainAndWait;
using ::taaco::testing::TrainPriorAndWait;
using Service = TaacoStack::Service;

// Feedback-ingest never sends a retrain by itself here (the test calls
// Train and TrainPrior), and the prior trains only when asked.
// The prior's guard leaves two contributors out (half the default's
// trainings).
std::unique_ptr<TaacoStack> StartStack(const std::string& root = "") {
  return testing::StartTestStack(
      /*import_scores=*/false,
      {"--retrain_quiet_ms=3600000", "--retrain_max_delay_ms=3600000"},
      {"--prior_retrain_interval=0", "--config_overrides=max_epochs=40",
       "--prior_check_contributors=2"},
      {}, root);
}

// The small vocabulary plus one state variable of this user's own.
std::string VocabularyWith(const std::string& own_variable) {
  return absl::StrReplaceAll(
      testing::kSmallVocabulary,
      {{"\"weekend\"]", absl::StrCat("\"weekend\", \"", own_variable, "\"]")}});
}

// `count` tasks in the dataset's preferences.jsonl form: later when
// `own_variable` holds, else `adaptation`, because the object is sharp.
std::string TasksJsonl(int count, const std::string& own_variable,
                       const std::string& adaptation) {
  static const char* const kObjects[] = {"knife", "scissors", "glass", "plate",
                                         "towel"};
  std::string out;
  for (int i = 0; i < count; ++i) {
    const std::string object = kObjects[i % 5];
    absl::StrAppend(
        &out, "{\"action\": \"handling the ", object, " ", i,
        "\", \"activity\": \"tidying up\", \"object\": [\"", object,
        "\"], \"location\": [\"kitchen\"], \"preferences\": [",
        "{\"action\": \"do later\", \"conditions\": [\"", own_variable,
        "\"], \"explanations\": [], \"explanations_opposing\": []}, ",
        "{\"action\": \"", adaptation,
        "\", \"conditions\": [], \"explanations\": [[\"object\", \"", object,
        "\", \"is sharp\"]], \"explanations_opposing\": []}]}\n");
  }
  return out;
}

void Import(Clients& clients, const std::string& user, int tasks,
            const std::string& own_variable, std::optional<bool> consent,
            const std::string& adaptation = "do now") {
  v1::ImportPersonaRequest request;
  request.set_user_id(user);
  request.set_all_concepts_json(VocabularyWith(own_variable));
  request.set_preferences_jsonl(TasksJsonl(tasks, own_variable, adaptation));
  if (consent.has_value()) request.set_contribute_to_prior(*consent);
  grpc::ClientContext context;
  context.set_deadline(In(30));
  v1::ImportPersonaResponse response;
  const grpc::Status status =
      clients.feedback->ImportPersona(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.imported(), tasks);
}

grpc::Status SetConsent(Clients& clients, const std::string& user,
                        bool contribute, v1::PriorConsent* consent) {
  v1::SetPriorConsentRequest request;
  request.set_user_id(user);
  request.set_contribute(contribute);
  grpc::ClientContext context;
  context.set_deadline(In(10));
  return clients.feedback->SetPriorConsent(&context, request, consent);
}

v1::PriorConsent GetConsent(Clients& clients, const std::string& user) {
  v1::GetPriorConsentRequest request;
  request.set_user_id(user);
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::PriorConsent consent;
  const grpc::Status status =
      clients.feedback->GetPriorConsent(&context, request, &consent);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return consent;
}

// A Predict of the small task with `variable` true.
grpc::Status PredictWith(Clients& clients, const std::string& user,
                         const std::string& variable,
                         v1::PredictResponse* response) {
  v1::PredictRequest request = testing::SmallPredict(user);
  v1::StateVariable* state = request.mutable_state()->add_variables();
  state->set_name(variable);
  state->set_value(true);
  request.set_num_explanations(2);
  return testing::Predict(*clients.personalization, request, response);
}

std::vector<std::string> Contributors(Clients& clients, int page_size) {
  std::vector<std::string> out;
  std::string token;
  do {
    v1::ListPriorContributorsRequest request;
    request.set_page_size(page_size);
    request.set_page_token(token);
    grpc::ClientContext context;
    context.set_deadline(In(10));
    v1::ListPriorContributorsResponse page;
    const grpc::Status status =
        clients.feedback->ListPriorContributors(&context, request, &page);
    EXPECT_TRUE(status.ok()) << status.error_message();
    if (!status.ok()) break;
    out.insert(out.end(), page.user_ids().begin(), page.user_ids().end());
    token = page.next_page_token();
  } while (!token.empty());
  return out;
}

TEST(PopulationPriorEndToEndTest,
     OnlyConsentingUsersTrainThePriorAndRevokingTakesThemOut) {
  testing::ScratchDirectory root;
  std::unique_ptr<TaacoStack> stack = StartStack(root.path());
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  // A user who consents (through the import) and one who never did, each
  // with a state variable nobody else has.
  Import(clients, "prior-yes", 3, "a dog is inside", true);
  Import(clients, "prior-no", 5, "a cat is inside", std::nullopt);
  EXPECT_TRUE(GetConsent(clients, "prior-yes").contribute());
  EXPECT_TRUE(GetConsent(clients, "prior-yes").has_updated_at());
  EXPECT_FALSE(GetConsent(clients, "prior-no").contribute());
  EXPECT_FALSE(GetConsent(clients, "prior-no").has_updated_at());
  EXPECT_EQ(Contributors(clients, 0), std::vector<std::string>{"prior-yes"});

  const v1::TrainResponse first = TrainPriorAndWait(clients);
  EXPECT_GT(first.model_version(), 0);
  EXPECT_EQ(first.contributors(), 1);
  EXPECT_EQ(first.feedback_count(), 3);  // prior-yes's three, none of five
  // A user nobody has feedback of is answered by the prior, which knows the
  // consenting user's variable and not the other's.
  v1::PredictResponse answer;
  ASSERT_TRUE(
      PredictWith(clients, "prior-stranger", "a dog is inside", &answer).ok());
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_PRIOR);
  EXPECT_EQ(answer.model_version(), first.model_version());
  EXPECT_EQ(answer.probabilities_size(), 4);
  EXPECT_GE(answer.explanations_size(), 1);
  grpc::Status unknown =
      PredictWith(clients, "prior-stranger", "a cat is inside", &answer);
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(unknown.error_message().find("state.variables[0].name"),
            std::string::npos)
      << unknown.error_message();

  // Nothing changed: the prior stays as it is.
  EXPECT_EQ(TrainPriorAndWait(clients).model_version(), first.model_version());

  // The consents swap: the next prior reads only the other user's feedback.
  v1::PriorConsent consent;
  ASSERT_TRUE(SetConsent(clients, "prior-no", true, &consent).ok());
  EXPECT_TRUE(consent.contribute());
  ASSERT_TRUE(SetConsent(clients, "prior-yes", false, &consent).ok());
  EXPECT_FALSE(consent.contribute());
  EXPECT_EQ(Contributors(clients, 0), std::vector<std::string>{"prior-no"});
  const v1::TrainResponse second = TrainPriorAndWait(clients);
  EXPECT_GT(second.model_version(), first.model_version());
  EXPECT_EQ(second.contributors(), 1);
  EXPECT_EQ(second.feedback_count(), 5);
  ASSERT_TRUE(
      PredictWith(clients, "prior-stranger", "a cat is inside", &answer).ok());
  EXPECT_EQ(answer.model_version(), second.model_version());
  EXPECT_EQ(PredictWith(clients, "prior-stranger", "a dog is inside", &answer)
                .error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  {
    // The prior that learnt from the revoked user is not kept as a
    // fallback version either.
    absl::StatusOr<std::unique_ptr<ModelStore>> models = ModelStore::Open(
        TaacoStack::DatabasePath(root.path(), Service::kPersonalization));
    ASSERT_TRUE(models.ok()) << models.status();
    absl::StatusOr<std::optional<ModelRecord>> older =
        (*models)->Serving(ModelStore::kPriorOwner, second.model_version());
    ASSERT_TRUE(older.ok()) << older.status();
    EXPECT_FALSE(older->has_value());
  }

  // Nobody consents any more: no prior, and a user without a model is told
  // so as before.
  ASSERT_TRUE(SetConsent(clients, "prior-no", false, &consent).ok());
  const v1::TrainResponse none = TrainPriorAndWait(clients);
  EXPECT_EQ(none.model_version(), 0);
  EXPECT_EQ(none.contributors(), 0);
  const grpc::Status no_model =
      testing::Predict(*clients.personalization,
                       testing::SmallPredict("prior-stranger"), &answer);
  EXPECT_EQ(no_model.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST(PopulationPriorEndToEndTest,
     ConsentIsValidatedPagedAndDeletedWithTheUser) {
  std::unique_ptr<TaacoStack> stack = StartStack();
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  v1::PriorConsent consent;
  const grpc::Status empty = SetConsent(clients, "", true, &consent);
  EXPECT_EQ(empty.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(empty.error_message().find("user_id"), std::string::npos);
  for (const char* user : {"page-c", "page-a", "page-b", "page-d"}) {
    ASSERT_TRUE(SetConsent(clients, user, true, &consent).ok());
  }
  ASSERT_TRUE(SetConsent(clients, "page-d", false, &consent).ok());
  const std::vector<std::string> expected = {"page-a", "page-b", "page-c"};
  EXPECT_EQ(Contributors(clients, 2), expected);  // two pages
  EXPECT_EQ(Contributors(clients, 1), expected);

  {
    v1::ListPriorContributorsRequest request;
    request.set_page_size(100000);
    grpc::ClientContext context;
    v1::ListPriorContributorsResponse page;
    const grpc::Status status =
        clients.feedback->ListPriorContributors(&context, request, &page);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("page_size"), std::string::npos);
  }

  // DeleteUser forgets the consent with everything else.
  v1::DeleteUserRequest request;
  request.set_user_id("page-b");
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::DeleteUserResponse deleted;
  ASSERT_TRUE(clients.feedback->DeleteUser(&context, request, &deleted).ok());
  EXPECT_FALSE(GetConsent(clients, "page-b").contribute());
  EXPECT_FALSE(GetConsent(clients, "page-b").has_updated_at());
  EXPECT_EQ(Contributors(clients, 0),
            (std::vector<std::string>{"page-a", "page-c"}));
}

TEST(PopulationPriorEndToEndTest,
     ANewUserIsAnsweredByThePriorUntilTheirOwnModelTrains) {
  std::unique_ptr<TaacoStack> stack = StartStack();
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  Import(clients, "prior-donor", 4, "a dog is inside", true);
  const v1::TrainResponse prior = TrainPriorAndWait(clients);
  ASSERT_GT(prior.model_version(), 0);

  const std::string user = "prior-newcomer";
  v1::PredictResponse answer;
  ASSERT_TRUE(PredictWith(clients, user, "user is asleep", &answer).ok());
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_PRIOR);
  EXPECT_EQ(answer.model_version(), prior.model_version());

  // Their first feedback: their own model, started from the prior.
  testing::GiveSmallVocabulary(*clients.feedback, user);
  const v1::TrainResponse first = TrainAndWait(clients, user);
  EXPECT_EQ(first.model_version(), 1);
  EXPECT_TRUE(first.from_prior());
  EXPECT_FALSE(first.warm_started());
  ASSERT_TRUE(PredictWith(clients, user, "user is asleep", &answer).ok());
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_USER);
  EXPECT_EQ(answer.model_version(), 1);
  // Their own vocabulary now: the donor's variable is not theirs.
  EXPECT_EQ(PredictWith(clients, user, "a dog is inside", &answer).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);

  // More feedback: the retrain continues from their model.
  v1::SubmitFeedbackResponse submitted;
  ASSERT_TRUE(
      testing::Submit(*clients.feedback,
                      testing::SmallTask(user, 1, v1::ADAPTATION_REMIND),
                      &submitted)
          .ok());
  const v1::TrainResponse warm = TrainAndWait(clients, user);
  EXPECT_EQ(warm.model_version(), 2);
  EXPECT_EQ(warm.feedback_count(), 2);
  EXPECT_TRUE(warm.warm_started());
  // Asked again with nothing new: the model stands.
  const v1::TrainResponse again = TrainAndWait(clients, user);
  EXPECT_EQ(again.model_version(), 2);
  EXPECT_FALSE(again.warm_started());

  // Deleted feedback must leave no trace in the weights: a full retrain.
  v1::DeleteFeedbackRequest remove;
  remove.set_user_id(user);
  remove.set_feedback_id(submitted.feedback_id());
  grpc::ClientContext context;
  context.set_deadline(In(10));
  v1::DeleteFeedbackResponse removed;
  ASSERT_TRUE(
      clients.feedback->DeleteFeedback(&context, remove, &removed).ok());
  const v1::TrainResponse full = TrainAndWait(clients, user);
  EXPECT_EQ(full.model_version(), 3);
  EXPECT_EQ(full.feedback_count(), 1);
  EXPECT_FALSE(full.warm_started());
  EXPECT_TRUE(full.from_prior());
  ASSERT_TRUE(PredictWith(clients, user, "user is asleep", &answer).ok());
  EXPECT_EQ(answer.model_source(), v1::MODEL_SOURCE_USER);
  EXPECT_EQ(answer.model_version(), 3);
}

}  // namespace
}  // namespace taaco

namespace taaco {
namespace {

// The guard: households that contradict the rest make a prior that answers
// each left-out household worse, so the serving prior stays and TrainPrior
// says why; a contributor of the serving prior revoking overrules it.
TEST(PopulationPriorEndToEndTest,
     AWorsePriorDoesNotReplaceTheServingOneUnlessConsentEnds) {
  std::unique_ptr<TaacoStack> stack = StartStack();
  ASSERT_NE(stack, nullptr);
  Clients clients(*stack);
  for (const char* user : {"agree-1", "agree-2", "agree-3"}) {
    Import(clients, user, 4, "a dog is inside", true);
  }
  const v1::TrainResponse first = TrainPriorAndWait(clients);
  ASSERT_GT(first.model_version(), 0);
  EXPECT_FALSE(first.rejected());
  EXPECT_GT(first.replay().points(), 0);
  std::cout << "consistent households: " << first.replay().DebugString();

  // As many households again who want the opposite of the same tasks.
  for (const char* user : {"oppose-1", "oppose-2", "oppose-3"}) {
    Import(clients, user, 4, "a dog is inside", true, "no action");
  }
  const v1::TrainResponse second = TrainPriorAndWait(clients);
  std::cout << "with contradicting households: " << second.DebugString();
  EXPECT_TRUE(second.rejected());
  EXPECT_NE(second.rejection_reason().find("left out"), std::string::npos)
      << second.rejection_reason();
  EXPECT_EQ(second.model_version(), first.model_version());
  EXPECT_EQ(second.baseline_replay().accuracy(), first.replay().accuracy());
  EXPECT_LT(second.replay().accuracy(), second.baseline_replay().accuracy());
  v1::PredictResponse answer;
  ASSERT_TRUE(
      PredictWith(clients, "prior-stranger", "a dog is inside", &answer).ok());
  EXPECT_EQ(answer.model_version(), first.model_version());
  // Asked again with nothing changed: still the serving prior.
  EXPECT_EQ(TrainPriorAndWait(clients).model_version(), first.model_version());
  {
    grpc::ClientContext context;
    context.set_deadline(In(20));
    v1::ListAuditEventsResponse events;
    ASSERT_TRUE(
        clients.personalization
            ->ListAuditEvents(&context, v1::ListAuditEventsRequest(), &events)
            .ok());
    int promoted = 0, rejected = 0;
    for (const v1::AuditEvent& event : events.events()) {
      promoted += event.method() == "prior_promoted";
      rejected += event.method() == "prior_rejected";
    }
    EXPECT_EQ(promoted, 1);
    EXPECT_EQ(rejected, 1);
  }

  // One of the serving prior's contributors revokes: it must go, whatever
  // the figures of the one that replaces it.
  v1::PriorConsent consent;
  ASSERT_TRUE(SetConsent(clients, "agree-1", false, &consent).ok());
  const v1::TrainResponse third = TrainPriorAndWait(clients);
  EXPECT_FALSE(third.rejected()) << third.rejection_reason();
  EXPECT_GT(third.model_version(), first.model_version());
  EXPECT_EQ(third.contributors(), 5);
}

}  // namespace
}  // namespace taaco
