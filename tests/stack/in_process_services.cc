#include "tests/stack/in_process_services.h"

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/testing/service_process.h"

namespace taaco::testing {
namespace {

template <typename Service>
std::unique_ptr<grpc::Server> Serve(Service* service) {
  grpc::ServerBuilder builder;
  builder.RegisterService(service);
  return builder.BuildAndStart();
}

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz set-up failed: %s\n", what);
    std::abort();
  }
}

Vocabulary SmallVocabulary() {
  Vocabulary vocabulary;
  vocabulary.concepts[static_cast<int>(ComponentType::kAction)] = {"is noisy"};
  vocabulary.concepts[static_cast<int>(ComponentType::kActivity)] = {
      "is a chore"};
  vocabulary.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is sharp", "is fragile"};
  vocabulary.concepts[static_cast<int>(ComponentType::kLocation)] = {
      "is outdoors"};
  vocabulary.state_variables = {"user is asleep", "guests are present"};
  return vocabulary;
}

v1::SubmitFeedbackRequest Feedback(int index) {
  v1::SubmitFeedbackRequest request;
  request.set_user_id(InProcessServices::kUser);
  request.set_client_request_id(absl::StrCat("seed-", index));
  request.mutable_task()->set_action(absl::StrCat("handling thing ", index));
  request.mutable_task()->set_activity("tidying up");
  request.mutable_task()->add_objects(index == 0 ? "knife" : "glass");
  request.mutable_task()->add_locations("kitchen");
  v1::Preference* level = request.add_preferences();
  level->set_adaptation(index == 0 ? v1::ADAPTATION_REMIND
                                   : v1::ADAPTATION_DO_NOW);
  v1::ConceptRef* why = level->add_explanations();
  why->set_component_type(v1::COMPONENT_TYPE_OBJECT);
  why->set_component(request.task().objects(0));
  why->set_concept_text("is sharp");
  return request;
}

}  // namespace

InProcessServices::InProcessServices() {
  char pattern[] = "/tmp/taaco-fuzz-XXXXXX";
  Check(mkdtemp(pattern) != nullptr, "mkdtemp");
  directory_ = pattern;

  absl::StatusOr<std::unique_ptr<ScoreCache>> cache =
      ScoreCache::Open(directory_ + "/scoring.db");
  Check(cache.ok(), "score cache");
  scoring_ = std::make_unique<ConceptScoringService>(ConceptScoringOptions(),
                                                     *std::move(cache));
  scoring_server_ = Serve(scoring_.get());
  scoring_stub_ = v1::ConceptScoring::NewStub(
      scoring_server_->InProcessChannel(grpc::ChannelArguments()));

  // feedback-ingest on a loopback port known in advance, so that
  // personalization's channel to it exists before it serves.
  const std::string feedback_address =
      absl::StrCat("127.0.0.1:", ServiceProcess::ReserveFreePort());
  feedback_channel_ =
      grpc::CreateChannel(feedback_address, grpc::InsecureChannelCredentials());
  feedback_stub_ = v1::FeedbackIngest::NewStub(feedback_channel_);

  absl::StatusOr<std::unique_ptr<ModelStore>> model_store =
      ModelStore::Open(directory_ + "/personalization.db");
  Check(model_store.ok(), "model store");
  model_store_ = *std::move(model_store);
  absl::StatusOr<std::unique_ptr<SqlDatabase>> journal_db =
      OpenSqlDatabase(directory_ + "/personalization.db", ModelStore::Schema());
  Check(journal_db.ok(), "decision journal");
  journal_ = std::make_unique<DecisionJournal>(*std::move(journal_db),
                                               DecisionJournal::Options());
  PersonalizationOptions options;
  options.journal = journal_.get();
  // A few epochs: these callers train often, and only code paths matter.
  options.model_config.max_epochs = 3;
  options.model_config.layers = 2;
  personalization_ = std::make_unique<PersonalizationService>(
      options, model_store_.get(), scoring_stub_.get(), feedback_stub_.get());
  personalization_server_ = Serve(personalization_.get());
  personalization_channel_ =
      personalization_server_->InProcessChannel(grpc::ChannelArguments());
  personalization_stub_ =
      v1::Personalization::NewStub(personalization_channel_);

  absl::StatusOr<std::unique_ptr<FeedbackStore>> feedback_store =
      FeedbackStore::Open(directory_ + "/feedback.db", SmallVocabulary());
  Check(feedback_store.ok(), "feedback store");
  feedback_store_ = *std::move(feedback_store);
  RetrainSchedulerOptions scheduler_options;
  scheduler_options.poll_interval = absl::ZeroDuration();  // nothing sent
  scheduler_ = std::make_unique<RetrainScheduler>(
      feedback_store_.get(),
      [](const std::string&) { return absl::OkStatus(); }, scheduler_options);
  feedback_ = std::make_unique<FeedbackIngestService>(
      feedback_store_.get(), scheduler_.get(), personalization_stub_.get());
  feedback_host_ = std::make_unique<ServiceHost>("feedback-ingest");
  feedback_host_->AddService(feedback_.get(), "taaco.v1.FeedbackIngest");
  Check(feedback_host_->Start(feedback_address, "").ok(), "feedback host");

  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext context;
    v1::SubmitFeedbackResponse response;
    const grpc::Status status =
        feedback_stub_->SubmitFeedback(&context, Feedback(i), &response);
    Check(status.ok(),
          absl::StrCat("seed feedback: ", status.error_message()).c_str());
  }
  grpc::ClientContext context;
  v1::TrainRequest train;
  train.set_user_id(kUser);
  train.set_wait(true);
  v1::TrainResponse trained;
  Check(personalization_stub_->Train(&context, train, &trained).ok(),
        "seed model");
}

InProcessServices::~InProcessServices() {
  const auto now = std::chrono::system_clock::now();
  feedback_host_->Shutdown(0);
  personalization_server_->Shutdown(now);
  scoring_server_->Shutdown(now);
  std::filesystem::remove_all(directory_);
}

}  // namespace taaco::testing
