// Historian import format of `fmpc ingest --csv FILE`: one sample per line,
//
//   tag,timestamp,value[,quality]
//
// - tag: the historian tag; may be double-quoted ("a,b" with "" for a quote inside).
// - timestamp: µs since the Unix epoch (integer) or RFC 3339 with an offset (client/timestamp.h).
// - value: a decimal number in the tag's engineering units; "nan" only when quality is BAD.
// - quality: GOOD, UNCERTAIN or BAD (any case) or 0/1/2; absent or empty = GOOD.
// A first line whose first field is "tag" (any case) is a header and is skipped; blank lines and
// lines starting with '#' are skipped. Anything else that does not parse is an error naming the
// line number and the field: "data.csv:12: value: expected a number, got 'abc'". The reader
// stops at the first malformed line (an import should not half-succeed silently).
//
// Thread-safety: a CsvSampleReader is used by one thread.
#ifndef FMPC_CLIENT_CSV_SAMPLES_H_
#define FMPC_CLIENT_CSV_SAMPLES_H_

#include <cstdint>
#include <istream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace fmpc {

enum class CsvQuality { kGood = 0, kUncertain = 1, kBad = 2 };

struct CsvSample {
  std::string tag;
  std::int64_t timestamp_us = 0;  // µs UTC
  double value = 0.0;             // engineering units
  CsvQuality quality = CsvQuality::kGood;
};

// Parses one data line (no header/comment handling). `where` prefixes errors ("f.csv:3").
absl::StatusOr<CsvSample> ParseCsvSampleLine(absl::string_view line, absl::string_view where);

class CsvSampleReader {
 public:
  // `in` must outlive the reader. `source_name` is used in error messages.
  CsvSampleReader(std::istream* in, std::string source_name);

  // Appends up to `max_samples` samples to `out` (cleared first). Returns OK with an empty `out`
  // at end of input; INVALID_ARGUMENT "SOURCE:LINE: field: ..." on a malformed line.
  absl::Status ReadBatch(int max_samples, std::vector<CsvSample>* out);

  std::int64_t line_number() const { return line_number_; }
  std::int64_t bytes_read() const { return bytes_read_; }

 private:
  std::istream* in_;
  std::string source_name_;
  std::int64_t line_number_ = 0;
  std::int64_t bytes_read_ = 0;
  bool first_content_line_ = true;  // only this line may be a header
};

}  // namespace fmpc

#endif  // FMPC_CLIENT_CSV_SAMPLES_H_
