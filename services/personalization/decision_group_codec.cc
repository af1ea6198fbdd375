#include "services/personalization/decision_group_codec.h"

#include "absl/strings/str_cat.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/time_util.h"
#include "google/protobuf/wire_format_lite.h"
#include "taaco/storage/decision_group.pb.h"

namespace taaco {
namespace {

using google::protobuf::internal::WireFormatLite;
using google::protobuf::io::CodedOutputStream;
using google::protobuf::util::TimeUtil;

// zstd's fastest level: the records repeat their field and state names,
// so that even it stores a decision in a fraction of its bytes.
constexpr int kCompressionLevel = 1;

// A stored group decompresses to at most this: the journal closes a group
// at 256 kB, plus one more record, which the RPC limits keep under the
// ports' message size.
constexpr unsigned long long kMaxGroupBytes = 32ull << 20;

void WriteLengthDelimited(int field, absl::string_view bytes,
                          CodedOutputStream& out) {
  out.WriteTag(WireFormatLite::MakeTag(
      field, WireFormatLite::WIRETYPE_LENGTH_DELIMITED));
  out.WriteVarint32(static_cast<uint32_t>(bytes.size()));
  out.WriteRaw(bytes.data(), static_cast<int>(bytes.size()));
}

// A submessage field, as the wire format writes it.
void WriteMessageField(int field, const google::protobuf::MessageLite& message,
                       CodedOutputStream& out) {
  out.WriteTag(WireFormatLite::MakeTag(
      field, WireFormatLite::WIRETYPE_LENGTH_DELIMITED));
  out.WriteVarint32(static_cast<uint32_t>(message.ByteSizeLong()));
  message.SerializeWithCachedSizes(&out);
}

absl::Status Corrupt(absl::string_view what) {
  return absl::DataLossError(absl::StrCat(
      "a stored decision group is corrupt (", what, ") and cannot be read"));
}

}  // namespace

DecisionGroupCodec::DecisionGroupCodec()
    : compressor_(ZSTD_createCCtx(), ZSTD_freeCCtx),
      decompressor_(ZSTD_createDCtx(), ZSTD_freeDCtx) {}

DecisionGroupCodec::~DecisionGroupCodec() = default;

void DecisionGroupCodec::SerializeRecord(const std::string& decision_id,
                                         int64_t decided_unix_ms,
                                         const std::string& caller_subject,
                                         const v1::Task& task,
                                         const v1::WorldState& state,
                                         const v1::PredictResponse& answer,
                                         std::string& record) {
  record.clear();
  google::protobuf::io::StringOutputStream stream(&record);
  CodedOutputStream out(&stream);
  WriteLengthDelimited(v1::Decision::kDecisionIdFieldNumber, decision_id, out);
  WriteMessageField(v1::Decision::kDecidedAtFieldNumber,
                    TimeUtil::MillisecondsToTimestamp(decided_unix_ms), out);
  if (!caller_subject.empty()) {
    WriteLengthDelimited(v1::Decision::kCallerSubjectFieldNumber,
                         caller_subject, out);
  }
  WriteMessageField(v1::Decision::kTaskFieldNumber, task, out);
  WriteMessageField(v1::Decision::kStateFieldNumber, state, out);
  WriteMessageField(v1::Decision::kAnswerFieldNumber, answer, out);
}

std::string DecisionGroupCodec::RecordOf(v1::Decision decision) {
  decision.clear_user_id();
  decision.mutable_answer()->clear_decision_id();
  return decision.SerializeAsString();
}

absl::Status DecisionGroupCodec::Encode(
    absl::Span<const absl::string_view> records, std::string& stored) {
  // A DecisionGroup on the wire is its records, each as field 1.
  raw_.clear();
  {
    google::protobuf::io::StringOutputStream stream(&raw_);
    CodedOutputStream out(&stream);
    for (absl::string_view record : records) {
      WriteLengthDelimited(storage::DecisionGroup::kDecisionsFieldNumber,
                           record, out);
    }
  }
  stored.resize(ZSTD_compressBound(raw_.size()));
  const size_t size =
      ZSTD_compressCCtx(compressor_.get(), stored.data(), stored.size(),
                        raw_.data(), raw_.size(), kCompressionLevel);
  if (ZSTD_isError(size)) {
    return absl::InternalError(
        absl::StrCat("compressing decisions: ", ZSTD_getErrorName(size)));
  }
  stored.resize(size);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<v1::Decision>> DecisionGroupCodec::Decode(
    const std::string& stored, const std::string& user_id) {
  const unsigned long long size =
      ZSTD_getFrameContentSize(stored.data(), stored.size());
  if (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN ||
      size > kMaxGroupBytes) {
    return Corrupt("its size");
  }
  raw_.resize(static_cast<size_t>(size));
  const size_t got =
      ZSTD_decompressDCtx(decompressor_.get(), raw_.data(), raw_.size(),
                          stored.data(), stored.size());
  if (ZSTD_isError(got) || got != raw_.size()) return Corrupt("compression");
  storage::DecisionGroup group;
  if (!group.ParseFromString(raw_)) return Corrupt("its records");
  std::vector<v1::Decision> decisions;
  decisions.reserve(group.decisions_size());
  for (v1::Decision& decision : *group.mutable_decisions()) {
    decision.set_user_id(user_id);
    decision.mutable_answer()->set_decision_id(decision.decision_id());
    decisions.push_back(std::move(decision));
  }
  return decisions;
}

}  // namespace taaco
