// A compact, versioned, little-endian binary format for rule-set BLOBs.
//
// Layout of every blob:
//   magic    4 bytes  (identifies the kind of blob, e.g. "FR1\0" for a raw rule set)
//   version  u32      (format version of that kind; readers accept a range)
//   payload  ...      (the fields written by the caller, in the order written)
//   crc32    u32      (CRC-32/IEEE, reflected polynomial 0xEDB88320, over magic..payload)
//
// Encoding: every integer and float is little-endian regardless of the host; doubles and floats
// are stored as their IEEE-754 bit patterns, so a round trip is bit-exact (NaN payloads and
// signed zeros included). Vectors and strings are a u64 element count followed by the elements.
//
// Safety: BlobReader never allocates from an unchecked length. Every count is checked against
// the bytes actually left in the payload (count × element size ≤ remaining) and against a
// caller-given maximum before anything is reserved, so a corrupted or hostile blob yields a
// Status, never a huge allocation or an out-of-bounds read.
//
// Errors (all absl::Status, messages name the field being read):
//   DATA_LOSS          truncated blob, checksum mismatch, trailing bytes, length beyond the data
//   INVALID_ARGUMENT   wrong magic (not this kind of blob), length above the caller's maximum
//   UNIMPLEMENTED      a version outside the reader's supported range
//
// Ownership and thread-safety: BlobWriter owns its buffer; BlobReader views the caller's bytes,
// which must outlive it. Neither is thread-safe; both are cheap to create.
#ifndef FMPC_CORE_RULES_BINARY_IO_H_
#define FMPC_CORE_RULES_BINARY_IO_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

// Size of the fixed header (magic + version) and trailer (crc32) in bytes.
inline constexpr size_t kBlobHeaderBytes = 8;
inline constexpr size_t kBlobTrailerBytes = 4;

// CRC-32/IEEE (as zlib's crc32) of `data`, continuing from `crc` (0 to start).
uint32_t Crc32(std::string_view data, uint32_t crc = 0);

class BlobWriter {
 public:
  // `magic` must be exactly 4 bytes (asserted: a programmer error).
  BlobWriter(std::string_view magic, uint32_t version);

  void PutU8(uint8_t v);
  void PutU32(uint32_t v);
  void PutI32(int32_t v);
  void PutU64(uint64_t v);
  void PutI64(int64_t v);
  void PutF32(float v);
  void PutF64(double v);
  void PutBool(bool v) { PutU8(v ? 1 : 0); }
  // u64 count, then the bytes.
  void PutString(std::string_view s);
  // u64 count, then the elements.
  void PutDoubles(std::span<const double> v);
  void PutU32s(std::span<const uint32_t> v);
  void PutU64s(std::span<const uint64_t> v);

  // Bytes written so far (header and payload, no trailer yet).
  size_t size() const { return buf_.size(); }

  // Appends the checksum and returns the finished blob. The writer is empty afterwards.
  std::string Finish();

 private:
  std::string buf_;
};

class BlobReader {
 public:
  // Checks size, magic, checksum and that the version lies in [min_version, max_version].
  // The blob's bytes must outlive the reader.
  static absl::StatusOr<BlobReader> Open(std::string_view blob, std::string_view magic,
                                         uint32_t min_version, uint32_t max_version);

  uint32_t version() const { return version_; }
  // Payload bytes not read yet.
  size_t remaining() const { return end_ - pos_; }

  // Each Get names the field for the error message. On error the output is unchanged.
  absl::Status GetU8(std::string_view field, uint8_t* v);
  absl::Status GetU32(std::string_view field, uint32_t* v);
  absl::Status GetI32(std::string_view field, int32_t* v);
  absl::Status GetU64(std::string_view field, uint64_t* v);
  absl::Status GetI64(std::string_view field, int64_t* v);
  absl::Status GetF32(std::string_view field, float* v);
  absl::Status GetF64(std::string_view field, double* v);
  // Only 0 and 1 are accepted.
  absl::Status GetBool(std::string_view field, bool* v);
  absl::Status GetString(std::string_view field, size_t max_len, std::string* s);
  absl::Status GetDoubles(std::string_view field, size_t max_count, std::vector<double>* v);
  absl::Status GetU32s(std::string_view field, size_t max_count, std::vector<uint32_t>* v);
  absl::Status GetU64s(std::string_view field, size_t max_count, std::vector<uint64_t>* v);

  // Reads a u64 element count for a caller-defined array of records of `element_bytes` each
  // (≥ 1), checked against the remaining payload and `max_count`. Use it before reserving.
  absl::Status GetCount(std::string_view field, size_t element_bytes, size_t max_count,
                        size_t* count);

  // OK when the whole payload was consumed; DATA_LOSS ("trailing bytes") otherwise.
  absl::Status ExpectEnd() const;

 private:
  BlobReader(std::string_view payload, uint32_t version)
      : data_(payload.data()), pos_(0), end_(payload.size()), version_(version) {}

  absl::Status Take(std::string_view field, size_t n, const char** p);
  template <typename U>
  absl::Status GetVector(std::string_view field, size_t max_count, std::vector<U>* v);

  const char* data_;
  size_t pos_;
  size_t end_;
  uint32_t version_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_RULES_BINARY_IO_H_
