#include "core/rules/binary_io.h"

#include <array>
#include <bit>
#include <cassert>
#include <type_traits>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"

namespace fmpc {
namespace {

constexpr std::array<uint32_t, 256> MakeCrcTable() {
  std::array<uint32_t, 256> table{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (0xEDB88320u ^ (c >> 1)) : (c >> 1);
    table[i] = c;
  }
  return table;
}
constexpr std::array<uint32_t, 256> kCrcTable = MakeCrcTable();

// Byte-by-byte little-endian encoding keeps the format independent of the host's byte order.
template <typename U>
void AppendLittleEndian(U v, std::string* buf) {
  for (size_t i = 0; i < sizeof(U); ++i) {
    buf->push_back(static_cast<char>(static_cast<uint8_t>(v >> (8 * i))));
  }
}

template <typename U>
U LoadLittleEndian(const char* p) {
  U v = 0;
  for (size_t i = 0; i < sizeof(U); ++i) {
    v = static_cast<U>(v | (static_cast<U>(static_cast<uint8_t>(p[i])) << (8 * i)));
  }
  return v;
}

// Debian's abseil is built with its own string_view type, which does not convert from
// std::string_view: every std::string_view goes through here on its way into absl.
absl::string_view Absl(std::string_view s) { return absl::string_view(s.data(), s.size()); }

}  // namespace

uint32_t Crc32(std::string_view data, uint32_t crc) {
  uint32_t c = ~crc;
  for (char ch : data) c = kCrcTable[(c ^ static_cast<uint8_t>(ch)) & 0xFFu] ^ (c >> 8);
  return ~c;
}

BlobWriter::BlobWriter(std::string_view magic, uint32_t version) {
  assert(magic.size() == 4);
  buf_.append(magic.data(), 4);
  PutU32(version);
}

void BlobWriter::PutU8(uint8_t v) { buf_.push_back(static_cast<char>(v)); }
void BlobWriter::PutU32(uint32_t v) { AppendLittleEndian(v, &buf_); }
void BlobWriter::PutI32(int32_t v) { AppendLittleEndian(std::bit_cast<uint32_t>(v), &buf_); }
void BlobWriter::PutU64(uint64_t v) { AppendLittleEndian(v, &buf_); }
void BlobWriter::PutI64(int64_t v) { AppendLittleEndian(std::bit_cast<uint64_t>(v), &buf_); }
void BlobWriter::PutF32(float v) { AppendLittleEndian(std::bit_cast<uint32_t>(v), &buf_); }
void BlobWriter::PutF64(double v) { AppendLittleEndian(std::bit_cast<uint64_t>(v), &buf_); }

void BlobWriter::PutString(std::string_view s) {
  PutU64(s.size());
  buf_.append(s.data(), s.size());
}

void BlobWriter::PutDoubles(std::span<const double> v) {
  PutU64(v.size());
  buf_.reserve(buf_.size() + 8 * v.size());
  for (double d : v) PutF64(d);
}

void BlobWriter::PutU32s(std::span<const uint32_t> v) {
  PutU64(v.size());
  for (uint32_t d : v) PutU32(d);
}

void BlobWriter::PutU64s(std::span<const uint64_t> v) {
  PutU64(v.size());
  for (uint64_t d : v) PutU64(d);
}

std::string BlobWriter::Finish() {
  const uint32_t crc = Crc32(buf_);
  AppendLittleEndian(crc, &buf_);
  std::string out = std::move(buf_);
  buf_.clear();
  return out;
}

absl::StatusOr<BlobReader> BlobReader::Open(std::string_view blob, std::string_view magic,
                                            uint32_t min_version, uint32_t max_version) {
  assert(magic.size() == 4);
  if (blob.size() < kBlobHeaderBytes + kBlobTrailerBytes) {
    return absl::DataLossError(
        absl::StrCat("blob: truncated, ", blob.size(), " bytes is shorter than the ",
                     kBlobHeaderBytes + kBlobTrailerBytes, "-byte header and trailer"));
  }
  if (blob.substr(0, 4) != magic) {
    return absl::InvalidArgumentError(absl::StrCat("blob: bad magic, expected \"",
                                                   absl::CEscape(Absl(magic)), "\", got \"",
                                                   absl::CEscape(Absl(blob.substr(0, 4))), "\""));
  }
  const size_t body = blob.size() - kBlobTrailerBytes;
  const uint32_t stored = LoadLittleEndian<uint32_t>(blob.data() + body);
  const uint32_t computed = Crc32(blob.substr(0, body));
  if (stored != computed) {
    return absl::DataLossError(
        absl::StrCat("blob: checksum mismatch, stored ", stored, ", computed ", computed));
  }
  // The version is read after the checksum so that a corrupted version is reported as
  // corruption, not as a format the reader does not know.
  const uint32_t version = LoadLittleEndian<uint32_t>(blob.data() + 4);
  if (version < min_version || version > max_version) {
    return absl::UnimplementedError(absl::StrCat("blob: format version ", version,
                                                 " is not supported, expected [", min_version, ", ",
                                                 max_version, "]"));
  }
  return BlobReader(blob.substr(kBlobHeaderBytes, body - kBlobHeaderBytes), version);
}

absl::Status BlobReader::Take(std::string_view field, size_t n, const char** p) {
  if (n > remaining()) {
    return absl::DataLossError(
        absl::StrCat(Absl(field), ": truncated, needs ", n, " bytes, ", remaining(), " left"));
  }
  *p = data_ + pos_;
  pos_ += n;
  return absl::OkStatus();
}

absl::Status BlobReader::GetU8(std::string_view field, uint8_t* v) {
  const char* p = nullptr;
  if (absl::Status s = Take(field, 1, &p); !s.ok()) return s;
  *v = static_cast<uint8_t>(*p);
  return absl::OkStatus();
}

absl::Status BlobReader::GetU32(std::string_view field, uint32_t* v) {
  const char* p = nullptr;
  if (absl::Status s = Take(field, 4, &p); !s.ok()) return s;
  *v = LoadLittleEndian<uint32_t>(p);
  return absl::OkStatus();
}

absl::Status BlobReader::GetI32(std::string_view field, int32_t* v) {
  uint32_t u = 0;
  if (absl::Status s = GetU32(field, &u); !s.ok()) return s;
  *v = std::bit_cast<int32_t>(u);
  return absl::OkStatus();
}

absl::Status BlobReader::GetU64(std::string_view field, uint64_t* v) {
  const char* p = nullptr;
  if (absl::Status s = Take(field, 8, &p); !s.ok()) return s;
  *v = LoadLittleEndian<uint64_t>(p);
  return absl::OkStatus();
}

absl::Status BlobReader::GetI64(std::string_view field, int64_t* v) {
  uint64_t u = 0;
  if (absl::Status s = GetU64(field, &u); !s.ok()) return s;
  *v = std::bit_cast<int64_t>(u);
  return absl::OkStatus();
}

absl::Status BlobReader::GetF32(std::string_view field, float* v) {
  uint32_t u = 0;
  if (absl::Status s = GetU32(field, &u); !s.ok()) return s;
  *v = std::bit_cast<float>(u);
  return absl::OkStatus();
}

absl::Status BlobReader::GetF64(std::string_view field, double* v) {
  uint64_t u = 0;
  if (absl::Status s = GetU64(field, &u); !s.ok()) return s;
  *v = std::bit_cast<double>(u);
  return absl::OkStatus();
}

absl::Status BlobReader::GetBool(std::string_view field, bool* v) {
  uint8_t u = 0;
  if (absl::Status s = GetU8(field, &u); !s.ok()) return s;
  if (u > 1) {
    return absl::DataLossError(absl::StrCat(Absl(field), ": bool must be 0 or 1, got ", u));
  }
  *v = (u == 1);
  return absl::OkStatus();
}

absl::Status BlobReader::GetCount(std::string_view field, size_t element_bytes, size_t max_count,
                                  size_t* count) {
  assert(element_bytes >= 1);
  const size_t saved = pos_;
  uint64_t n = 0;
  if (absl::Status s = GetU64(field, &n); !s.ok()) return s;
  if (n > max_count) {
    pos_ = saved;
    return absl::InvalidArgumentError(
        absl::StrCat(Absl(field), ": count ", n, " exceeds the maximum ", max_count));
  }
  // Division, not multiplication, so that a huge count cannot overflow the check.
  if (n > remaining() / element_bytes) {
    pos_ = saved;
    return absl::DataLossError(absl::StrCat(Absl(field), ": count ", n, " of ", element_bytes,
                                            "-byte elements exceeds the ", remaining(),
                                            " bytes left"));
  }
  *count = static_cast<size_t>(n);
  return absl::OkStatus();
}

absl::Status BlobReader::GetString(std::string_view field, size_t max_len, std::string* s) {
  size_t n = 0;
  if (absl::Status st = GetCount(field, 1, max_len, &n); !st.ok()) return st;
  const char* p = nullptr;
  if (absl::Status st = Take(field, n, &p); !st.ok()) return st;
  s->assign(p, n);
  return absl::OkStatus();
}

template <typename U>
absl::Status BlobReader::GetVector(std::string_view field, size_t max_count, std::vector<U>* v) {
  size_t n = 0;
  if (absl::Status st = GetCount(field, sizeof(U), max_count, &n); !st.ok()) return st;
  const char* p = nullptr;
  if (absl::Status st = Take(field, n * sizeof(U), &p); !st.ok()) return st;
  std::vector<U> out(n);
  for (size_t i = 0; i < n; ++i) {
    if constexpr (std::is_same_v<U, double>) {
      out[i] = std::bit_cast<double>(LoadLittleEndian<uint64_t>(p + 8 * i));
    } else {
      out[i] = LoadLittleEndian<U>(p + sizeof(U) * i);
    }
  }
  *v = std::move(out);
  return absl::OkStatus();
}

absl::Status BlobReader::GetDoubles(std::string_view field, size_t max_count,
                                    std::vector<double>* v) {
  return GetVector(field, max_count, v);
}
absl::Status BlobReader::GetU32s(std::string_view field, size_t max_count,
                                 std::vector<uint32_t>* v) {
  return GetVector(field, max_count, v);
}
absl::Status BlobReader::GetU64s(std::string_view field, size_t max_count,
                                 std::vector<uint64_t>* v) {
  return GetVector(field, max_count, v);
}

absl::Status BlobReader::ExpectEnd() const {
  if (remaining() != 0) {
    return absl::DataLossError(
        absl::StrCat("blob: ", remaining(), " trailing bytes after the last field"));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
