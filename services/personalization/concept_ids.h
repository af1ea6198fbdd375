#ifndef TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_
#define TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_

#include <cstddef>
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
// user's model and the shared score map must agree on them. Ids are never
// reassigned, and at most `capacity` are given: past that, concepts get
// kNone and their scores are simply not kept locally (they are fetched),
// so users adding ever new concepts cannot grow this without bound.
class ConceptIds {
 public:
  static constexpr uint32_t kNone = 0xffffffffu;
  static constexpr size_t kDefaultCapacity = 65536;

  static ConceptIds& Global();

  explicit ConceptIds(size_t capacity = kDefaultCapacity)
      : capacity_(capacity) {}
  ConceptIds(const ConceptIds&) = delete;
  ConceptIds& operator=(const ConceptIds&) = delete;

  // The text's id, assigned on first sight; kNone once `capacity` ids are
  // given. Thread-safe.
  uint32_t Intern(absl::string_view normalized_concept);
  // The text's id if it has one; assigns none. Thread-safe.
  std::optional<uint32_t> Find(absl::string_view normalized_concept) const;

 private:
  const size_t capacity_;
  mutable absl::Mutex mutex_;
  absl::flat_hash_map<std::string, uint32_t> ids_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_CONCEPT_IDS_H_
