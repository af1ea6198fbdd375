#ifndef TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_
#define TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace taaco {

// Small integer ids for normalized concept texts, so that a warm Predict
// finds each of its task's scores by an integer instead of hashing and
// comparing the concept's text once per pair. Process-wide, because every
// user's model and the shared score map must agree on them; ids are never
// forgotten (a concept costs a few dozen bytes, and all users' concepts
// together are few).
class ConceptIds {
 public:
  static ConceptIds& Global();

  ConceptIds() = default;
  ConceptIds(const ConceptIds&) = delete;
  ConceptIds& operator=(const ConceptIds&) = delete;

  // The text's id, assigned on first sight. Thread-safe.
  uint32_t Intern(absl::string_view normalized_concept);
  // The text's id if it has one; assigns none. Thread-safe.
  std::optional<uint32_t> Find(absl::string_view normalized_concept) const;

 private:
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, uint32_t> ids_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_
