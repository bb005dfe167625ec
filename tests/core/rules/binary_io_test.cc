#include "core/rules/binary_io.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace fmpc {
namespace {

constexpr std::string_view kMagic = "TST1";

std::string SampleBlob() {
  BlobWriter w(kMagic, 3);
  w.PutU8(0xAB);
  w.PutU32(0xDEADBEEFu);
  w.PutI32(-7);
  w.PutU64(0x0123456789ABCDEFull);
  w.PutI64(-1234567890123ll);
  w.PutF32(1.5f);
  w.PutF64(-0.0);
  w.PutBool(true);
  w.PutString(std::string_view("tag/with\0nul", 12));
  const std::vector<double> d = {1.0, std::numeric_limits<double>::quiet_NaN(), -2.5e-300,
                                 std::numeric_limits<double>::infinity()};
  w.PutDoubles(d);
  const std::vector<uint32_t> u32 = {1, 2, 0xFFFFFFFFu};
  w.PutU32s(u32);
  const std::vector<uint64_t> u64 = {};
  w.PutU64s(u64);
  return w.Finish();
}

// A version-1 blob of what `write` puts.
std::string V1Blob(const std::function<void(BlobWriter&)>& write) {
  BlobWriter w(kMagic, 1);
  write(w);
  return w.Finish();
}

TEST(BinaryIo, Crc32MatchesTheStandardCheckValue) {
  // The CRC-32/IEEE check value of "123456789".
  EXPECT_EQ(Crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(Crc32(""), 0u);
  // Incremental use equals one pass.
  EXPECT_EQ(Crc32("6789", Crc32("12345")), 0xCBF43926u);
}

TEST(BinaryIo, EncodingIsLittleEndianWithHeaderAndTrailer) {
  BlobWriter w(kMagic, 2);
  w.PutU32(0x01020304u);
  const std::string blob = w.Finish();
  ASSERT_EQ(blob.size(), kBlobHeaderBytes + 4 + kBlobTrailerBytes);
  EXPECT_EQ(blob.substr(0, 4), "TST1");
  EXPECT_EQ(static_cast<uint8_t>(blob[4]), 2);  // version, low byte first
  EXPECT_EQ(static_cast<uint8_t>(blob[7]), 0);
  EXPECT_EQ(static_cast<uint8_t>(blob[8]), 0x04);
  EXPECT_EQ(static_cast<uint8_t>(blob[11]), 0x01);
  const uint32_t crc = Crc32(std::string_view(blob).substr(0, 12));
  EXPECT_EQ(static_cast<uint8_t>(blob[12]), crc & 0xFFu);
  EXPECT_EQ(static_cast<uint8_t>(blob[15]), crc >> 24);
}

TEST(BinaryIo, RoundTripIsBitExact) {
  const std::string blob = SampleBlob();
  auto r = BlobReader::Open(blob, kMagic, 1, 3);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->version(), 3u);
  uint8_t u8 = 0;
  uint32_t u32 = 0;
  int32_t i32 = 0;
  uint64_t u64 = 0;
  int64_t i64 = 0;
  float f32 = 0;
  double f64 = 1;
  bool b = false;
  std::string s;
  std::vector<double> d;
  std::vector<uint32_t> v32;
  std::vector<uint64_t> v64 = {9};
  ASSERT_TRUE(r->GetU8("u8", &u8).ok());
  ASSERT_TRUE(r->GetU32("u32", &u32).ok());
  ASSERT_TRUE(r->GetI32("i32", &i32).ok());
  ASSERT_TRUE(r->GetU64("u64", &u64).ok());
  ASSERT_TRUE(r->GetI64("i64", &i64).ok());
  ASSERT_TRUE(r->GetF32("f32", &f32).ok());
  ASSERT_TRUE(r->GetF64("f64", &f64).ok());
  ASSERT_TRUE(r->GetBool("b", &b).ok());
  ASSERT_TRUE(r->GetString("s", 100, &s).ok());
  ASSERT_TRUE(r->GetDoubles("d", 100, &d).ok());
  ASSERT_TRUE(r->GetU32s("v32", 100, &v32).ok());
  ASSERT_TRUE(r->GetU64s("v64", 100, &v64).ok());
  EXPECT_TRUE(r->ExpectEnd().ok());
  EXPECT_EQ(u8, 0xAB);
  EXPECT_EQ(u32, 0xDEADBEEFu);
  EXPECT_EQ(i32, -7);
  EXPECT_EQ(u64, 0x0123456789ABCDEFull);
  EXPECT_EQ(i64, -1234567890123ll);
  EXPECT_EQ(f32, 1.5f);
  EXPECT_EQ(std::bit_cast<uint64_t>(f64), std::bit_cast<uint64_t>(-0.0));
  EXPECT_TRUE(b);
  EXPECT_EQ(s, std::string("tag/with\0nul", 12));  // embedded NUL kept
  ASSERT_EQ(d.size(), 4u);
  EXPECT_EQ(d[0], 1.0);
  EXPECT_EQ(std::bit_cast<uint64_t>(d[1]),
            std::bit_cast<uint64_t>(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(d[2], -2.5e-300);
  EXPECT_TRUE(std::isinf(d[3]));
  EXPECT_EQ(v32, (std::vector<uint32_t>{1, 2, 0xFFFFFFFFu}));
  EXPECT_TRUE(v64.empty());
}

TEST(BinaryIo, EveryTruncationIsDataLoss) {
  const std::string blob = SampleBlob();
  for (size_t len = 0; len < blob.size(); ++len) {
    auto r = BlobReader::Open(std::string_view(blob).substr(0, len), kMagic, 1, 3);
    EXPECT_FALSE(r.ok()) << "length " << len;
  }
}

TEST(BinaryIo, EveryFlippedBitIsDetected) {
  const std::string blob = SampleBlob();
  for (size_t i = 0; i < blob.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      std::string bad = blob;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      auto r = BlobReader::Open(bad, kMagic, 1, 3);
      ASSERT_FALSE(r.ok()) << "byte " << i << " bit " << bit;
    }
  }
}

TEST(BinaryIo, BadMagicIsInvalidArgument) {
  const std::string blob = SampleBlob();
  auto r = BlobReader::Open(blob, "XXXX", 1, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("magic"), std::string_view::npos);
}

TEST(BinaryIo, ChecksumMismatchIsDataLoss) {
  std::string blob = SampleBlob();
  blob[10] = static_cast<char>(blob[10] ^ 0x10);
  auto r = BlobReader::Open(blob, kMagic, 1, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(r.status().message().find("checksum"), std::string_view::npos);
}

TEST(BinaryIo, UnsupportedVersionIsUnimplemented) {
  const std::string blob = SampleBlob();  // version 3
  for (auto [lo, hi] : {std::pair<uint32_t, uint32_t>{4, 9}, {1, 2}}) {
    auto r = BlobReader::Open(blob, kMagic, lo, hi);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kUnimplemented);
    EXPECT_NE(r.status().message().find("version 3"), std::string_view::npos);
  }
}

// A blob whose checksum is valid but whose declared length is absurd must fail before any
// allocation: the reader compares the count with the bytes actually present.
TEST(BinaryIo, AbsurdLengthIsRejectedWithoutAllocating) {
  const std::string blob = V1Blob([](BlobWriter& w) {
    w.PutU64(std::numeric_limits<uint64_t>::max() / 2);  // pretends to be a vector count
    w.PutF64(1.0);
  });
  {
    auto r = BlobReader::Open(blob, kMagic, 1, 1);
    ASSERT_TRUE(r.ok());
    std::vector<double> d = {42.0};
    absl::Status s = r->GetDoubles("consequents", std::numeric_limits<size_t>::max(), &d);
    EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
    EXPECT_NE(s.message().find("consequents"), std::string_view::npos);
    EXPECT_EQ(d, std::vector<double>{42.0});  // untouched on error
  }
  {
    auto r = BlobReader::Open(blob, kMagic, 1, 1);
    ASSERT_TRUE(r.ok());
    std::string s;
    EXPECT_EQ(r->GetString("name", std::numeric_limits<size_t>::max(), &s).code(),
              absl::StatusCode::kDataLoss);
  }
}

TEST(BinaryIo, LengthAboveCallerMaximumIsInvalidArgument) {
  const std::string blob =
      V1Blob([](BlobWriter& w) { w.PutDoubles(std::vector<double>(10, 1.0)); });
  auto r = BlobReader::Open(blob, kMagic, 1, 1);
  ASSERT_TRUE(r.ok());
  std::vector<double> d;
  absl::Status s = r->GetDoubles("alpha", 9, &d);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("alpha"), std::string_view::npos);
  // A failed count check does not consume the count: a correct read still works.
  EXPECT_TRUE(r->GetDoubles("alpha", 10, &d).ok());
  EXPECT_EQ(d.size(), 10u);
}

TEST(BinaryIo, ReadingPastTheEndIsDataLossNamingTheField) {
  const std::string blob = V1Blob([](BlobWriter& w) { w.PutU32(5); });
  auto r = BlobReader::Open(blob, kMagic, 1, 1);
  ASSERT_TRUE(r.ok());
  uint64_t v = 0;
  absl::Status s = r->GetU64("rule_count", &v);
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("rule_count"), std::string_view::npos);
  uint32_t u = 0;
  EXPECT_TRUE(r->GetU32("rule_count", &u).ok());
  EXPECT_EQ(u, 5u);
  uint8_t b = 0;
  EXPECT_FALSE(r->GetU8("extra", &b).ok());
}

TEST(BinaryIo, TrailingBytesAreReported) {
  const std::string blob = V1Blob([](BlobWriter& w) {
    w.PutU32(5);
    w.PutU8(1);
  });
  auto r = BlobReader::Open(blob, kMagic, 1, 1);
  ASSERT_TRUE(r.ok());
  uint32_t u = 0;
  ASSERT_TRUE(r->GetU32("a", &u).ok());
  EXPECT_EQ(r->remaining(), 1u);
  EXPECT_EQ(r->ExpectEnd().code(), absl::StatusCode::kDataLoss);
}

TEST(BinaryIo, BoolOtherThanZeroOrOneIsCorruption) {
  const std::string blob = V1Blob([](BlobWriter& w) { w.PutU8(2); });
  auto r = BlobReader::Open(blob, kMagic, 1, 1);
  ASSERT_TRUE(r.ok());
  bool b = false;
  EXPECT_EQ(r->GetBool("quantized", &b).code(), absl::StatusCode::kDataLoss);
}

TEST(BinaryIo, CountChecksElementSize) {
  const std::string blob = V1Blob([](BlobWriter& w) {
    w.PutU64(3);                              // three records ...
    for (int i = 0; i < 5; ++i) w.PutU32(1);  // ... of 8 bytes need 24 bytes, 20 present
  });
  auto r = BlobReader::Open(blob, kMagic, 1, 1);
  ASSERT_TRUE(r.ok());
  size_t n = 0;
  EXPECT_EQ(r->GetCount("records", 8, 100, &n).code(), absl::StatusCode::kDataLoss);
  EXPECT_TRUE(r->GetCount("records", 4, 100, &n).ok());
  EXPECT_EQ(n, 3u);
}

TEST(BinaryIo, WriterIsReusableAfterFinishOnlyAsEmpty) {
  BlobWriter w(kMagic, 1);
  w.PutU8(1);
  EXPECT_EQ(w.size(), kBlobHeaderBytes + 1);
  const std::string blob = w.Finish();
  EXPECT_EQ(blob.size(), kBlobHeaderBytes + 1 + kBlobTrailerBytes);
  EXPECT_EQ(w.size(), 0u);
}

}  // namespace
}  // namespace fmpc
