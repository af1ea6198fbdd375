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
  std::string key;
  AppendKey(pair, key);
  return key;
}

void ScoreFetcher::AppendKey(const ConceptPair& pair, std::string& key) {
  key += static_cast<char>('0' + static_cast<int>(pair.type));
  key += '\x1f';
  AppendNormalizedText(pair.item, key);
  key += '\x1f';
  AppendNormalizedText(pair.concept_text, key);
}

ConceptScoreTable ScoreFetcher::Scores::Table(
    const std::vector<ConceptPair>& pairs) const {
  ConceptScoreTable table;
  for (size_t i = 0; i < pairs.size() && i < in_order.size(); ++i) {
    table.Set(pairs[i].type, pairs[i].item, pairs[i].concept_text, in_order[i]);
  }
  return table;
}

absl::StatusOr<ScoreFetcher::Scores> ScoreFetcher::Fetch(
    const std::vector<ConceptPair>& pairs, bool cache_only) {
  Scores out;
  out.in_order.assign(pairs.size(), 0.0);
  std::vector<size_t> remote;
  {
    std::string key;  // one buffer for every pair's key
    absl::ReaderMutexLock lock(&mutex_);
    for (size_t i = 0; i < pairs.size(); ++i) {
      key.clear();
      AppendKey(pairs[i], key);
      auto it = local_.find(key);
      if (it != local_.end()) {
        out.in_order[i] = it->second;
      } else {
        remote.push_back(i);
      }
    }
  }
  constexpr size_t kBatch = 1024;  // concept-scoring's per-call limit
  for (size_t begin = 0; begin < remote.size(); begin += kBatch) {
    const std::vector<size_t> chunk(
        remote.begin() + begin,
        remote.begin() + std::min(remote.size(), begin + kBatch));
    if (absl::Status status = FetchRemote(pairs, chunk, cache_only, out);
        !status.ok()) {
      return status;
    }
  }
  return out;
}

absl::Status ScoreFetcher::FetchRemote(const std::vector<ConceptPair>& pairs,
                                       const std::vector<size_t>& indices,
                                       bool cache_only, Scores& out) {
  v1::ScoreRequest request;
  request.set_cache_only(cache_only);
  for (size_t index : indices) {
    const ConceptPair& pair = pairs[index];
    v1::ScoreQuery* query = request.add_queries();
    query->set_component_type(ComponentTypeToProto(pair.type));
    query->set_component(pair.item);
    query->set_concept_text(pair.concept_text);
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
  if (response.results_size() != static_cast<int>(indices.size())) {
    return absl::InternalError(
        "concept-scoring answered the wrong number of results");
  }
  std::vector<size_t> failed;
  std::vector<std::pair<std::string, double>> rated;
  for (int i = 0; i < response.results_size(); ++i) {
    const v1::ScoreResult& result = response.results(i);
    const size_t index = indices[i];
    if (!result.error().empty()) {
      failed.push_back(index);
      continue;
    }
    out.in_order[index] = result.score();
    if (result.source() == v1::SCORE_SOURCE_ESTIMATED) {
      out.any_estimated = true;
    } else {
      rated.emplace_back(Key(pairs[index]), result.score());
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
    return FetchRemote(pairs, failed, /*cache_only=*/true, out);
  }
  return absl::OkStatus();
}

}  // namespace taaco
