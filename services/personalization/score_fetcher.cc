#include "services/personalization/score_fetcher.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/api/proto_conversion.h"
#include "common/client/call_deadline.h"
#include "common/util/text_normalization.h"
#include "services/personalization/concept_ids.h"

namespace taaco {

ScoreFetcher::ScoreFetcher(v1::ConceptScoring::StubInterface* stub,
                           absl::Duration deadline, size_t max_local_entries)
    : stub_(stub), deadline_(deadline), max_local_entries_(max_local_entries) {}

void ScoreFetcher::AppendItemKey(ComponentType type, absl::string_view item,
                                 std::string& key) {
  key += static_cast<char>('0' + static_cast<int>(type));
  key += '\x1f';
  AppendNormalizedText(item, key);
}

void ScoreFetcher::PairKeyParts(const ConceptPair& pair, std::string& item_key,
                                std::string& concept_text) {
  item_key.clear();
  AppendItemKey(pair.type, pair.item, item_key);
  concept_text.clear();
  AppendNormalizedText(pair.concept_text, concept_text);
}

const ScoreFetcher::ItemScores* ScoreFetcher::FindItemLocked(
    const std::string& item_key) const {
  const auto it = local_.find(item_key);
  return it == local_.end() ? nullptr : &it->second;
}

const double* ScoreFetcher::FindInItem(const ItemScores* item,
                                       uint32_t concept_id) {
  if (item == nullptr) return nullptr;
  const auto it = item->find(concept_id);
  return it == item->end() ? nullptr : &it->second;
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
  std::vector<ConceptPair> missing;
  std::vector<size_t> slots;
  // Keys first, so that the map's lock is taken once; a concept without an
  // id has no score here yet.
  std::vector<std::string> item_keys(pairs.size());
  std::vector<std::optional<uint32_t>> ids(pairs.size());
  std::string concept_text;
  for (size_t i = 0; i < pairs.size(); ++i) {
    PairKeyParts(pairs[i], item_keys[i], concept_text);
    ids[i] = ConceptIds::Global().Find(concept_text);
  }
  {
    absl::ReaderMutexLock lock(&mutex_);
    for (size_t i = 0; i < pairs.size(); ++i) {
      // A concept never interned has no score anywhere: no item lookup.
      if (const double* score =
              ids[i].has_value()
                  ? FindInItem(FindItemLocked(item_keys[i]), *ids[i])
                  : nullptr) {
        out.in_order[i] = *score;
        continue;
      }
      missing.push_back(pairs[i]);
      slots.push_back(i);
    }
  }
  if (absl::Status status = FetchMissing(missing, slots, cache_only, out);
      !status.ok()) {
    return status;
  }
  return out;
}

ScoreFetcher::ConceptKeys::ConceptKeys(const ServedModel& model) {
  if (!model.config().use_concepts) return;
  vocabulary_ = &model.vocabulary();
  std::string normalized;
  for (ComponentType type : kAllComponentTypes) {
    for (const std::string& text : vocabulary_->ConceptsOf(type)) {
      normalized.clear();
      AppendNormalizedText(text, normalized);
      ids_[static_cast<int>(type)].push_back(
          ConceptIds::Global().Intern(normalized));
    }
  }
}

absl::StatusOr<ScoreFetcher::Scores> ScoreFetcher::FetchForTask(
    const Task& task, const ConceptKeys& concepts, bool cache_only) {
  TaskScores partial = LookUpTask(task, concepts);
  if (absl::Status status = FetchRest(partial, cache_only); !status.ok()) {
    return status;
  }
  return std::move(partial.scores);
}

ScoreFetcher::TaskScores ScoreFetcher::LookUpTask(const Task& task,
                                                  const ConceptKeys& concepts) {
  TaskScores out;
  if (concepts.vocabulary_ == nullptr) return out;
  std::vector<double>& in_order = out.scores.in_order;
  std::string key;  // each item's key, in one buffer
  absl::ReaderMutexLock lock(&mutex_);
  for (ComponentType type : kAllComponentTypes) {
    const std::vector<uint32_t>& ids = concepts.ids_[static_cast<int>(type)];
    for (const std::string& item : task.Items(type)) {
      key.clear();
      AppendItemKey(type, item, key);
      const ItemScores* item_scores = FindItemLocked(key);
      for (size_t c = 0; c < ids.size(); ++c) {
        if (const double* score = FindInItem(item_scores, ids[c])) {
          in_order.push_back(*score);
          continue;
        }
        out.missing.push_back(
            {type, item, concepts.vocabulary_->ConceptsOf(type)[c]});
        out.slots.push_back(in_order.size());
        in_order.push_back(0.0);
      }
    }
  }
  return out;
}

absl::Status ScoreFetcher::FetchRest(TaskScores& partial, bool cache_only) {
  TaskScores* const partials[] = {&partial};
  return FetchRest(partials, cache_only);
}

absl::Status ScoreFetcher::FetchRest(absl::Span<TaskScores* const> partials,
                                     bool cache_only) {
  // Where each distinct missing pair's score goes: (partial, slot) pairs.
  struct Destination {
    TaskScores* partial;
    size_t slot;
  };
  std::vector<ConceptPair> distinct;
  std::vector<std::vector<Destination>> destinations;
  absl::flat_hash_map<std::string, size_t> index;
  for (TaskScores* partial : partials) {
    for (size_t m = 0; m < partial->missing.size(); ++m) {
      const ConceptPair& pair = partial->missing[m];
      const auto [it, inserted] = index.try_emplace(
          ConceptScoreTable::Key(pair.type, pair.item, pair.concept_text),
          distinct.size());
      if (inserted) {
        distinct.push_back(pair);
        destinations.emplace_back();
      }
      destinations[it->second].push_back({partial, partial->slots[m]});
    }
  }
  if (distinct.empty()) return absl::OkStatus();
  std::vector<size_t> slots(distinct.size());
  for (size_t i = 0; i < slots.size(); ++i) slots[i] = i;
  Scores fetched;
  fetched.in_order.assign(distinct.size(), 0.0);
  std::vector<bool> estimated(distinct.size(), false);
  if (absl::Status status =
          FetchMissing(distinct, slots, cache_only, fetched, &estimated);
      !status.ok()) {
    return status;
  }
  for (size_t i = 0; i < distinct.size(); ++i) {
    for (const Destination& to : destinations[i]) {
      to.partial->scores.in_order[to.slot] = fetched.in_order[i];
      if (estimated[i]) {
        to.partial->scores.MarkEstimated(to.slot, fetched.uncertainty[i]);
      }
    }
  }
  for (TaskScores* partial : partials) {
    partial->missing.clear();
    partial->slots.clear();
  }
  return absl::OkStatus();
}

absl::Status ScoreFetcher::FetchMissing(const std::vector<ConceptPair>& pairs,
                                        const std::vector<size_t>& slots,
                                        bool cache_only, Scores& out,
                                        std::vector<bool>* estimated) {
  constexpr size_t kBatch = 1024;  // concept-scoring's per-call limit
  for (size_t begin = 0; begin < pairs.size(); begin += kBatch) {
    const size_t end = std::min(pairs.size(), begin + kBatch);
    const std::vector<ConceptPair> chunk(pairs.begin() + begin,
                                         pairs.begin() + end);
    const std::vector<size_t> chunk_slots(slots.begin() + begin,
                                          slots.begin() + end);
    if (absl::Status status =
            FetchRemote(chunk, chunk_slots, cache_only, out, estimated);
        !status.ok()) {
      return status;
    }
  }
  return absl::OkStatus();
}

absl::Status ScoreFetcher::FetchRemote(const std::vector<ConceptPair>& pairs,
                                       const std::vector<size_t>& slots,
                                       bool cache_only, Scores& out,
                                       std::vector<bool>* estimated) {
  v1::ScoreRequest request;
  request.set_cache_only(cache_only);
  for (const ConceptPair& pair : pairs) {
    v1::ScoreQuery* query = request.add_queries();
    query->set_component_type(ComponentTypeToProto(pair.type));
    query->set_component(pair.item);
    query->set_concept_text(pair.concept_text);
  }
  grpc::ClientContext context;
  context.set_deadline(DeadlineIn(deadline_));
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
  std::vector<ConceptPair> failed;
  std::vector<size_t> failed_slots;
  std::vector<RatedPair> rated;
  std::string concept_text;  // each rated pair's, in one buffer
  for (int i = 0; i < response.results_size(); ++i) {
    const v1::ScoreResult& result = response.results(i);
    // A score outside [0, 1] (NaN included) is as good as none: it must
    // never reach a model.
    const bool valid = result.score() >= 0.0 && result.score() <= 1.0;
    if (!result.error().empty() || !valid) {
      if (cache_only) {
        return absl::InternalError(absl::StrCat(
            "concept-scoring gave no valid score for queries[", i, "]"));
      }
      failed.push_back(pairs[i]);
      failed_slots.push_back(slots[i]);
      continue;
    }
    out.in_order[slots[i]] = result.score();
    if (result.source() == v1::SCORE_SOURCE_ESTIMATED) {
      // NaN reads as knowing nothing.
      out.MarkEstimated(slots[i], std::isnan(result.uncertainty())
                                      ? 1.0
                                      : result.uncertainty());
      if (estimated != nullptr) (*estimated)[slots[i]] = true;
    } else {
      RatedPair& pair = rated.emplace_back();
      PairKeyParts(pairs[i], pair.item_key, concept_text);
      pair.concept_id = ConceptIds::Global().Intern(concept_text);
      pair.score = result.score();
    }
  }
  RememberLocally(std::move(rated));
  if (!failed.empty()) {
    // The LLM could not rate them: estimate, and say so.
    return FetchRemote(failed, failed_slots, /*cache_only=*/true, out,
                       estimated);
  }
  return absl::OkStatus();
}

void ScoreFetcher::Scores::MarkEstimated(size_t slot,
                                         double estimate_uncertainty) {
  any_estimated = true;
  uncertainty.resize(in_order.size(), 0.0);
  if (slot < uncertainty.size()) {
    uncertainty[slot] = std::clamp(estimate_uncertainty, 0.0, 1.0);
  }
}

void ScoreFetcher::RememberLocally(std::vector<RatedPair> rated) {
  if (rated.empty()) return;
  absl::MutexLock lock(&mutex_);
  // Bounded by pairs; starting over is simplest, and the scores come back
  // from concept-scoring's cache.
  if (local_pairs_ + rated.size() > max_local_entries_) {
    local_.clear();
    local_pairs_ = 0;
  }
  for (RatedPair& pair : rated) {
    if (pair.concept_id == ConceptIds::kNone) continue;  // no id to keep it by
    auto& by_concept = local_[std::move(pair.item_key)];
    if (by_concept.insert_or_assign(pair.concept_id, pair.score).second) {
      ++local_pairs_;
    }
  }
}

}  // namespace taaco
