#ifndef TAACO_SERVICES_PERSONALIZATION_DECISION_GROUP_CODEC_H_
#define TAACO_SERVICES_PERSONALIZATION_DECISION_GROUP_CODEC_H_

#include <zstd.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {

// How the decision journal stores decisions: each as a record (the
// v1::Decision without user_id, which is a column, and answer.decision_id,
// which repeats decision_id), and a group of one user's records as one
// storage::DecisionGroup, zstd-compressed. Not thread-safe: a codec keeps a
// zstd context for each direction and a buffer it reuses.
class DecisionGroupCodec {
 public:
  DecisionGroupCodec();
  ~DecisionGroupCodec();
  DecisionGroupCodec(const DecisionGroupCodec&) = delete;
  DecisionGroupCodec& operator=(const DecisionGroupCodec&) = delete;

  // The record of an answer, written field by field into `record` (its
  // buffer reused) without copying the messages into a v1::Decision.
  static void SerializeRecord(const std::string& decision_id,
                              int64_t decided_unix_ms,
                              const std::string& caller_subject,
                              const v1::Task& task, const v1::WorldState& state,
                              const v1::PredictResponse& answer,
                              std::string& record);
  // The record of a decision as Decode gives it back.
  static std::string RecordOf(v1::Decision decision);

  // `records`, oldest first, as one stored group.
  absl::Status Encode(absl::Span<const absl::string_view> records,
                      std::string& stored);
  // A stored group as whole decisions of `user_id`, oldest first;
  // DATA_LOSS if it is not one.
  absl::StatusOr<std::vector<v1::Decision>> Decode(const std::string& stored,
                                                   const std::string& user_id);

 private:
  std::string raw_;
  std::unique_ptr<ZSTD_CCtx, size_t (*)(ZSTD_CCtx*)> compressor_;
  std::unique_ptr<ZSTD_DCtx, size_t (*)(ZSTD_DCtx*)> decompressor_;
};

}  // namespace taaco

#endif  // TAACO_SERVICES_PERSONALIZATION_DECISION_GROUP_CODEC_H_
