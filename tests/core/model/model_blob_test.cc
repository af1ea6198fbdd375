// The model file format on its own: fields round-trip, and every kind of
// damage (magic, version, size, checksum, field bounds, names) is a clear
// error that allocates nothing absurd.
#include "common/core/model/model_blob.h"

#include <string>

#include "common/util/fnv_hash.h"
#include "gtest/gtest.h"

namespace taaco {
namespace {

std::string SampleBlob() {
  ModelBlobWriter writer;
  writer.PutU64(42);
  writer.PutString("config=1");
  writer.PutStringList({"a", "", "ccc"});
  nn::Matrix<float> matrix(2, 3);
  matrix << 1, -2, 3.5f, 0, 1e-30f, -0.f;
  writer.PutMatrix("weights", matrix);
  return writer.Finish();
}

// A blob with a valid header around `payload`, so that damage inside it
// gets past the checksum.
std::string WithHeader(const std::string& payload) {
  std::string blob = "TAACOMDL";
  auto append = [&blob](uint64_t value, int bytes) {
    for (int i = 0; i < bytes; ++i) {
      blob.push_back(static_cast<char>(value >> (8 * i)));
    }
  };
  append(kModelBlobVersion, 4);
  append(payload.size(), 8);
  append(Fnv1a64(payload), 8);
  return blob + payload;
}

TEST(ModelBlobTest, FieldsRoundTripExactly) {
  const std::string blob = SampleBlob();  // the reader reads it in place
  auto reader = ModelBlobReader::Open(blob);
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_EQ(*reader->GetU64(), 42u);
  EXPECT_EQ(*reader->GetString(), "config=1");
  EXPECT_EQ(*reader->GetStringList(),
            (std::vector<std::string>{"a", "", "ccc"}));
  nn::Matrix<float> matrix;
  ASSERT_TRUE(reader->GetMatrix("weights", matrix).ok());
  ASSERT_EQ(matrix.rows(), 2);
  ASSERT_EQ(matrix.cols(), 3);
  EXPECT_EQ(matrix(0, 2), 3.5f);
  EXPECT_EQ(matrix(1, 1), 1e-30f);
  EXPECT_TRUE(std::signbit(matrix(1, 2)));
  EXPECT_TRUE(reader->AtEnd());
  EXPECT_EQ(reader->GetU64().status().code(), absl::StatusCode::kDataLoss);
}

TEST(ModelBlobTest, DamagedHeadersAreRefused) {
  const std::string blob = SampleBlob();
  std::string magic = blob;
  magic[0] = 'X';
  EXPECT_EQ(ModelBlobReader::Open(magic).status().code(),
            absl::StatusCode::kDataLoss);
  std::string version = blob;
  version[8] = static_cast<char>(kModelBlobVersion + 1);
  EXPECT_EQ(ModelBlobReader::Open(version).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(
      ModelBlobReader::Open(blob.substr(0, blob.size() - 1)).status().code(),
      absl::StatusCode::kDataLoss);
  EXPECT_EQ(ModelBlobReader::Open(blob + "x").status().code(),
            absl::StatusCode::kDataLoss);
  for (size_t at = 28; at < blob.size(); at += 7) {
    std::string flipped = blob;
    flipped[at] ^= 0x10;
    EXPECT_EQ(ModelBlobReader::Open(flipped).status().code(),
              absl::StatusCode::kDataLoss)
        << "byte " << at;
  }
  EXPECT_FALSE(ModelBlobReader::Open("").ok());
}

TEST(ModelBlobTest, LengthsBeyondThePayloadAreDataLossNotAllocations) {
  // A string claiming 2^62 bytes, a list claiming 2^40 entries, a matrix
  // claiming 2^31 x 2^31 floats: each fails before allocating.
  ModelBlobWriter huge_string;
  huge_string.PutU64(uint64_t{1} << 62);
  const std::string string_blob = huge_string.Finish();
  auto reader = ModelBlobReader::Open(string_blob);
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(reader->GetString().status().code(), absl::StatusCode::kDataLoss);

  ModelBlobWriter huge_list;
  huge_list.PutU64(uint64_t{1} << 40);
  const std::string list_blob = huge_list.Finish();
  reader = ModelBlobReader::Open(list_blob);
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(reader->GetStringList().status().code(),
            absl::StatusCode::kDataLoss);

  ModelBlobWriter huge_matrix;
  huge_matrix.PutString("weights");
  huge_matrix.PutU64(uint64_t{1} << 31);
  huge_matrix.PutU64(uint64_t{1} << 31);
  const std::string matrix_blob = huge_matrix.Finish();
  reader = ModelBlobReader::Open(matrix_blob);
  ASSERT_TRUE(reader.ok());
  nn::Matrix<float> matrix;
  EXPECT_EQ(reader->GetMatrix("weights", matrix).code(),
            absl::StatusCode::kDataLoss);
}

TEST(ModelBlobTest, AMatrixUnderAnotherNameIsRefused) {
  const std::string blob = SampleBlob();
  auto reader = ModelBlobReader::Open(blob);
  ASSERT_TRUE(reader.ok());
  ASSERT_TRUE(reader->GetU64().ok());
  ASSERT_TRUE(reader->GetString().ok());
  ASSERT_TRUE(reader->GetStringList().ok());
  nn::Matrix<float> matrix;
  EXPECT_EQ(reader->GetMatrix("bias", matrix).code(),
            absl::StatusCode::kDataLoss);
}

TEST(ModelBlobTest, ATruncatedPayloadBehindAValidHeaderFailsCleanly) {
  const std::string blob = SampleBlob();
  const std::string payload = blob.substr(28);
  for (size_t length = 0; length < payload.size(); length += 5) {
    const std::string truncated = WithHeader(payload.substr(0, length));
    auto reader = ModelBlobReader::Open(truncated);
    ASSERT_TRUE(reader.ok());
    bool failed = false;
    nn::Matrix<float> matrix;
    failed |= !reader->GetU64().ok() || !reader->GetString().ok() ||
              !reader->GetStringList().ok() ||
              !reader->GetMatrix("weights", matrix).ok();
    EXPECT_TRUE(failed) << "length " << length;
  }
}

}  // namespace
}  // namespace taaco
