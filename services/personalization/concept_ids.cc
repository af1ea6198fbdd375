#include "services/personalization/concept_ids.h"

namespace taaco {

ConceptIds& ConceptIds::Global() {
  static ConceptIds* ids = new ConceptIds();  // never destroyed
  return *ids;
}

uint32_t ConceptIds::Intern(absl::string_view normalized_concept) {
  if (std::optional<uint32_t> id = Find(normalized_concept)) return *id;
  absl::MutexLock lock(&mutex_);
  if (auto it = ids_.find(normalized_concept); it != ids_.end()) {
    return it->second;
  }
  if (ids_.size() >= capacity_) return kNone;
  const uint32_t id = static_cast<uint32_t>(ids_.size());
  ids_.emplace(normalized_concept, id);
  return id;
}

std::optional<uint32_t> ConceptIds::Find(
    absl::string_view normalized_concept) const {
  absl::ReaderMutexLock lock(&mutex_);
  auto it = ids_.find(normalized_concept);
  if (it == ids_.end()) return std::nullopt;
  return it->second;
}

}  // namespace taaco
