#include "common/core/model/model_blob.h"

#include <cstring>

#include "absl/strings/str_cat.h"
#include "common/util/fnv_hash.h"

namespace taaco {
namespace {

constexpr absl::string_view kMagic = "TAACOMDL";
constexpr size_t kHeaderSize = 8 + 4 + 8 + 8;
// Guards against absurd sizes in a corrupted length field.
constexpr uint64_t kMaxElements = uint64_t{1} << 32;

template <typename Int>
void AppendInt(std::string& out, Int value) {
  for (size_t i = 0; i < sizeof(Int); ++i) {
    out.push_back(
        static_cast<char>((static_cast<uint64_t>(value) >> (8 * i)) & 0xff));
  }
}

template <typename Int>
Int ReadInt(absl::string_view bytes, size_t position) {
  uint64_t value = 0;
  for (size_t i = 0; i < sizeof(Int); ++i) {
    value |= uint64_t{static_cast<unsigned char>(bytes[position + i])}
             << (8 * i);
  }
  return static_cast<Int>(value);
}

}  // namespace

void ModelBlobWriter::PutU64(uint64_t value) { AppendInt(payload_, value); }

void ModelBlobWriter::PutString(absl::string_view text) {
  PutU64(text.size());
  payload_.append(text.data(), text.size());
}

void ModelBlobWriter::PutStringList(const std::vector<std::string>& list) {
  PutU64(list.size());
  for (const std::string& text : list) PutString(text);
}

void ModelBlobWriter::PutMatrix(absl::string_view name,
                                const nn::Matrix<float>& matrix) {
  PutString(name);
  PutU64(static_cast<uint64_t>(matrix.rows()));
  PutU64(static_cast<uint64_t>(matrix.cols()));
  static_assert(sizeof(float) == 4);
  for (Eigen::Index i = 0; i < matrix.size(); ++i) {
    uint32_t bits;
    std::memcpy(&bits, matrix.data() + i, 4);
    AppendInt(payload_, bits);
  }
}

std::string ModelBlobWriter::Finish() const {
  std::string blob(kMagic.data(), kMagic.size());
  AppendInt(blob, kModelBlobVersion);
  AppendInt(blob, static_cast<uint64_t>(payload_.size()));
  AppendInt(blob, Fnv1a64(payload_));
  blob += payload_;
  return blob;
}

absl::StatusOr<ModelBlobReader> ModelBlobReader::Open(absl::string_view blob) {
  if (blob.size() < kHeaderSize || blob.substr(0, kMagic.size()) != kMagic) {
    return absl::DataLossError("model blob: not a TAACo model (bad magic)");
  }
  const uint32_t version = ReadInt<uint32_t>(blob, 8);
  if (version != kModelBlobVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat("model blob: format version ", version,
                     ", this build reads ", kModelBlobVersion));
  }
  const uint64_t size = ReadInt<uint64_t>(blob, 12);
  const uint64_t checksum = ReadInt<uint64_t>(blob, 20);
  if (size != blob.size() - kHeaderSize) {
    return absl::DataLossError(absl::StrCat(
        "model blob: truncated or padded (payload ", blob.size() - kHeaderSize,
        " bytes, header says ", size, ")"));
  }
  const absl::string_view payload = blob.substr(kHeaderSize);
  if (Fnv1a64(payload) != checksum) {
    return absl::DataLossError("model blob: checksum mismatch (corrupted)");
  }
  return ModelBlobReader(payload);
}

absl::Status ModelBlobReader::Need(size_t bytes) const {
  if (bytes > payload_.size() - position_) {
    return absl::DataLossError("model blob: unexpected end of data");
  }
  return absl::OkStatus();
}

absl::StatusOr<uint64_t> ModelBlobReader::GetU64() {
  if (absl::Status status = Need(8); !status.ok()) return status;
  const uint64_t value = ReadInt<uint64_t>(payload_, position_);
  position_ += 8;
  return value;
}

absl::StatusOr<std::string> ModelBlobReader::GetString() {
  absl::StatusOr<uint64_t> size = GetU64();
  if (!size.ok()) return size.status();
  if (absl::Status status = Need(*size); !status.ok()) return status;
  std::string text(payload_.substr(position_, *size));
  position_ += *size;
  return text;
}

absl::StatusOr<std::vector<std::string>> ModelBlobReader::GetStringList() {
  absl::StatusOr<uint64_t> count = GetU64();
  if (!count.ok()) return count.status();
  if (*count > payload_.size()) {
    return absl::DataLossError("model blob: impossible list length");
  }
  std::vector<std::string> list;
  for (uint64_t i = 0; i < *count; ++i) {
    absl::StatusOr<std::string> text = GetString();
    if (!text.ok()) return text.status();
    list.push_back(*std::move(text));
  }
  return list;
}

absl::Status ModelBlobReader::GetMatrix(absl::string_view expected_name,
                                        nn::Matrix<float>& matrix) {
  absl::StatusOr<std::string> name = GetString();
  if (!name.ok()) return name.status();
  if (*name != expected_name) {
    return absl::DataLossError(absl::StrCat("model blob: expected tensor ",
                                            expected_name, ", found ", *name));
  }
  absl::StatusOr<uint64_t> rows = GetU64();
  if (!rows.ok()) return rows.status();
  absl::StatusOr<uint64_t> cols = GetU64();
  if (!cols.ok()) return cols.status();
  // Divided, not multiplied: a product of two corrupted sizes can wrap
  // around to a small number.
  if (*rows > kMaxElements || *cols > kMaxElements ||
      (*cols != 0 && *rows > kMaxElements / *cols)) {
    return absl::DataLossError("model blob: impossible tensor shape");
  }
  const uint64_t elements = *rows * *cols;
  if (absl::Status status = Need(elements * 4); !status.ok()) return status;
  matrix.resize(static_cast<Eigen::Index>(*rows),
                static_cast<Eigen::Index>(*cols));
  for (uint64_t i = 0; i < elements; ++i) {
    const uint32_t bits = ReadInt<uint32_t>(payload_, position_ + 4 * i);
    std::memcpy(matrix.data() + i, &bits, 4);
  }
  position_ += elements * 4;
  return absl::OkStatus();
}

}  // namespace taaco
