#ifndef TAACO_COMMON_CORE_TEXT_TEXT_EMBEDDER_H_
#define TAACO_COMMON_CORE_TEXT_TEXT_EMBEDDER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace taaco {

// Turns texts (concept phrases, component names) into fixed-width language
// embeddings. Pluggable: the embedded default works offline; a remote one
// asks the concept-scoring service.
class TextEmbedder {
 public:
  virtual ~TextEmbedder() = default;

  // Width of every vector this embedder returns.
  virtual int dimension() const = 0;

  // A stable name, e.g. "hashed-char-ngram-256"; models record it so that a
  // model is never fed embeddings of another kind.
  virtual std::string name() const = 0;

  // One L2-normalized vector per text, in order.
  virtual absl::StatusOr<std::vector<std::vector<float>>> Embed(
      const std::vector<std::string>& texts) const = 0;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_TEXT_TEXT_EMBEDDER_H_
