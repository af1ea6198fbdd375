#ifndef TAACO_COMMON_CORE_MODEL_MODEL_BLOB_H_
#define TAACO_COMMON_CORE_MODEL_MODEL_BLOB_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/base/attributes.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/core/nn/nn_tensor.h"

namespace taaco {

// The model file format: "TAACOMDL", u32 format version, u64 payload size,
// u64 FNV-1a checksum of the payload, then the payload of little-endian
// fields. The checksum turns any corruption into a clear error.
inline constexpr uint32_t kModelBlobVersion = 1;

class ModelBlobWriter {
 public:
  void PutU64(uint64_t value);
  void PutString(absl::string_view text);
  void PutStringList(const std::vector<std::string>& list);
  // Name, rows, cols, then row-major floats.
  void PutMatrix(absl::string_view name, const nn::Matrix<float>& matrix);
  // The whole blob, header included.
  std::string Finish() const;

 private:
  std::string payload_;
};

class ModelBlobReader {
 public:
  // Validates magic, version, size and checksum. The reader reads `blob`
  // in place: it must outlive the reader.
  static absl::StatusOr<ModelBlobReader> Open(
      absl::string_view blob ABSL_ATTRIBUTE_LIFETIME_BOUND);

  absl::StatusOr<uint64_t> GetU64();
  absl::StatusOr<std::string> GetString();
  absl::StatusOr<std::vector<std::string>> GetStringList();
  // Fails unless the stored name equals `expected_name`.
  absl::Status GetMatrix(absl::string_view expected_name,
                         nn::Matrix<float>& matrix);
  bool AtEnd() const { return position_ == payload_.size(); }

 private:
  explicit ModelBlobReader(absl::string_view payload) : payload_(payload) {}
  absl::Status Need(size_t bytes) const;

  absl::string_view payload_;
  size_t position_ = 0;
};

}  // namespace taaco

#endif  // TAACO_COMMON_CORE_MODEL_MODEL_BLOB_H_
