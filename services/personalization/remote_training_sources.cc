#include "services/personalization/remote_training_sources.h"

#include <chrono>
#include <functional>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/api/grpc_status.h"
#include "common/api/proto_conversion.h"
#include "common/client/call_deadline.h"
#include "common/util/status_macros.h"
#include "services/personalization/remote_embedder.h"

namespace taaco {
namespace {

absl::Status FromGrpc(const grpc::Status& status, absl::string_view what) {
  if (status.ok()) return absl::OkStatus();
  // Any transport-level failure of a dependency is "try again later".
  const bool down = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                    status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
  const absl::Status converted = FromGrpcStatus(status);
  return absl::Status(down ? absl::StatusCode::kUnavailable : converted.code(),
                      absl::StrCat(what, ": ", converted.message()));
}

// Reads a listing page by page: `read_page` gets a fresh context and the
// page's token and returns the next page's token, empty after the last.
absl::Status ReadEveryPage(
    const std::function<absl::StatusOr<std::string>(
        grpc::ClientContext&, const std::string&)>& read_page) {
  std::string page_token;
  do {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(absl::Seconds(30)));
    ASSIGN_OR_RETURN(page_token, read_page(context, page_token));
  } while (!page_token.empty());
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<UserFeedback> RemoteFeedbackSource::Read(
    const std::string& user_id) {
  UserFeedback out;
  {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(absl::Seconds(10)));
    v1::GetVocabularyRequest request;
    request.set_user_id(user_id);
    v1::Vocabulary vocabulary;
    RETURN_IF_ERROR(
        FromGrpc(stub_->GetVocabulary(&context, request, &vocabulary),
                 "feedback-ingest GetVocabulary"));
    out.vocabulary = VocabularyFromProto(vocabulary);
  }
  RETURN_IF_ERROR(ReadEveryPage(
      [&](grpc::ClientContext& context,
          const std::string& page_token) -> absl::StatusOr<std::string> {
        v1::ListFeedbackRequest request;
        request.set_user_id(user_id);
        request.set_page_size(1000);
        request.set_page_token(page_token);
        v1::ListFeedbackResponse page;
        RETURN_IF_ERROR(FromGrpc(stub_->ListFeedback(&context, request, &page),
                                 "feedback-ingest ListFeedback"));
        for (const v1::Feedback& record : page.feedback()) {
          ASSIGN_OR_RETURN(
              TaskFeedback task,
              TaskFeedbackFromProto(record.task(), record.preferences()));
          out.tasks.push_back(std::move(task));
          out.feedback_ids.push_back(record.feedback_id());
          out.corrects_decision.push_back(!record.decision_id().empty());
        }
        return page.next_page_token();
      }));
  return out;
}

absl::StatusOr<std::vector<std::string>>
RemoteFeedbackSource::PriorContributors() {
  std::vector<std::string> out;
  RETURN_IF_ERROR(ReadEveryPage(
      [&](grpc::ClientContext& context,
          const std::string& page_token) -> absl::StatusOr<std::string> {
        v1::ListPriorContributorsRequest request;
        request.set_page_token(page_token);
        v1::ListPriorContributorsResponse page;
        RETURN_IF_ERROR(
            FromGrpc(stub_->ListPriorContributors(&context, request, &page),
                     "feedback-ingest ListPriorContributors"));
        out.insert(out.end(), page.user_ids().begin(), page.user_ids().end());
        return page.next_page_token();
      }));
  return out;
}

absl::StatusOr<ConceptScoreTable> RemoteScoreSource::Scores(
    const std::vector<ConceptPair>& pairs) {
  ASSIGN_OR_RETURN(const ScoreFetcher::Scores scores,
                   fetcher_.Fetch(pairs, /*cache_only=*/false));
  return scores.Table(pairs);
}

absl::StatusOr<std::unique_ptr<TextEmbedder>> RemoteScoreSource::Embedder() {
  ASSIGN_OR_RETURN(std::unique_ptr<RemoteEmbedder> embedder,
                   RemoteEmbedder::Connect(stub_, absl::Seconds(30)));
  return std::unique_ptr<TextEmbedder>(std::move(embedder));
}

}  // namespace taaco
