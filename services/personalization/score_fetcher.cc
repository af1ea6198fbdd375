#include "services/personalization/score_fetcher.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/api/proto_conversion.h"
#include "common/util/text_normalization.h"

namespace taaco {

ScoreFetcher::ScoreFetcher(v1::ConceptScoring::StubInterface* stub,
                           absl::Duration deadline, size_t max_local_entries)
    : stub_(stub), deadline_(deadline), max_local_entries_(max_local_entries) {}

std::string ScoreFetcher::Key(const ConceptPair& pair) {
  return absl::StrCat(static_cast<int>(pair.type), "\x1f",
                      NormalizeText(pair.item), "\x1f",
                      NormalizeText(pair.concept_text));
}

absl::StatusOr<ScoreFetcher::Scores> ScoreFetcher::Fetch(
    const std::vector<ConceptPair>& pairs, bool cache_only) {
  Scores out;
  std::vector<const ConceptPair*> remote;
  {
    absl::ReaderMutexLock lock(&mutex_);
    for (const ConceptPair& pair : pairs) {
      auto it = local_.find(Key(pair));
      if (it != local_.end()) {
        out.table.Set(pair.type, pair.item, pair.concept_text, it->second);
      } else {
        remote.push_back(&pair);
      }
    }
  }
  if (remote.empty()) return out;
  constexpr size_t kBatch = 1024;  // concept-scoring's per-call limit
  for (size_t begin = 0; begin < remote.size(); begin += kBatch) {
    const std::vector<const ConceptPair*> chunk(
        remote.begin() + begin,
        remote.begin() + std::min(remote.size(), begin + kBatch));
    if (absl::Status status = FetchRemote(chunk, cache_only, out);
        !status.ok()) {
      return status;
    }
  }
  return out;
}

absl::Status ScoreFetcher::FetchRemote(
    const std::vector<const ConceptPair*>& pairs, bool cache_only,
    Scores& out) {
  v1::ScoreRequest request;
  request.set_cache_only(cache_only);
  for (const ConceptPair* pair : pairs) {
    v1::ScoreQuery* query = request.add_queries();
    query->set_component_type(ComponentTypeToProto(pair->type));
    query->set_component(pair->item);
    query->set_concept_text(pair->concept_text);
  }
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       absl::ToChronoMilliseconds(deadline_));
  v1::ScoreResponse response;
  const grpc::Status status = stub_->Score(&context, request, &response);
  if (!status.ok()) {
    return absl::UnavailableError(
        absl::StrCat("concept-scoring: ", status.error_message(), " (",
                     static_cast<int>(status.error_code()), ")"));
  }
  if (response.results_size() != static_cast<int>(pairs.size())) {
    return absl::InternalError(
        "concept-scoring answered the wrong number of results");
  }
  std::vector<const ConceptPair*> failed;
  std::vector<std::pair<std::string, double>> rated;
  for (int i = 0; i < response.results_size(); ++i) {
    const v1::ScoreResult& result = response.results(i);
    if (!result.error().empty()) {
      failed.push_back(pairs[i]);
      continue;
    }
    out.table.Set(pairs[i]->type, pairs[i]->item, pairs[i]->concept_text,
                  result.score());
    if (result.source() == v1::SCORE_SOURCE_ESTIMATED) {
      out.any_estimated = true;
    } else {
      rated.emplace_back(Key(*pairs[i]), result.score());
    }
  }
  if (!rated.empty()) {
    absl::MutexLock lock(&mutex_);
    if (local_.size() + rated.size() > max_local_entries_) local_.clear();
    for (auto& [key, score] : rated)
      local_.insert_or_assign(std::move(key), score);
  }
  if (!failed.empty()) {
    if (cache_only)
      return absl::InternalError("estimates failed for some pairs");
    // The LLM could not rate them: estimate, and say so.
    return FetchRemote(failed, /*cache_only=*/true, out);
  }
  return absl::OkStatus();
}

}  // namespace taaco
