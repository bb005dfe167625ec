// Historian import format of `fmpc ingest --csv FILE`, in either of the two shapes historians
// export:
//
//   long:  tag,timestamp,value[,quality]        one sample per line
//   wide:  timestamp,TAG-1,TAG-2[,TAG-1.quality]…   one instant per line, one column per tag
//
// The shape is read from the header: a first field "tag" is a long header; "timestamp", "time",
// "date", "datetime", "date/time", "time stamp" or "ts" (any case) starts a wide header, whose
// other fields name the tags, plus optional quality columns "TAG.quality" or "TAG quality" for
// a tag column of the header. A file without a header is long. A UTF-8 byte-order mark is
// skipped; blank lines and lines starting with '#' are skipped; fields may be double-quoted
// ("a,b" with "" for a quote inside). In a wide file an empty cell is no sample.
//
// - timestamp: a date-time "YYYY-MM-DDTHH:MM:SS[.ffffff]" (or with a space for the T) with an
//   offset ("Z", "+01:00"); without one only when a time zone is given (`--tz UTC`, `--tz
//   +01:00`, `--tz Europe/Berlin`), and a local time that a DST change skips or repeats is
//   refused. Or a number since the Unix epoch in `--time-unit` s, ms, us or ns (s and ms may
//   carry decimals); with the default `auto` the unit is the one under which the number is a date
//   in 1990–2100 (the units' ranges do not overlap) and any other number is refused as
//   ambiguous.
// - value: a decimal number in the tag's engineering units; "nan" only when quality is BAD.
// - quality: absent or empty = GOOD; GOOD, UNCERTAIN, BAD or an OPC UA symbolic name starting
//   with one of them ("Bad_SensorFailure", any case); 0/1/2 (GOOD/UNCERTAIN/BAD); an OPC DA
//   quality byte 3–255 (192 GOOD, 64–127 UNCERTAIN, below 64 BAD); an OPC UA status code in hex
//   ("0x80000000") or decimal ≥ 2^30, by its severity bits. `--quality-codes opc-da` reads every
//   number 0–255 as an OPC DA byte (so 0 is BAD, as in OPC DA), `opc-ua` every number as a
//   status code.
//
// Anything that does not parse is an error naming the line and the field or column:
// "data.csv:12: value: expected a number, got 'abc'". The reader stops at the first malformed
// line (an import should not half-succeed silently).
//
// Thread-safety: a CsvSampleReader is used by one thread.
#ifndef FMPC_CLIENT_CSV_SAMPLES_H_
#define FMPC_CLIENT_CSV_SAMPLES_H_

#include <cstdint>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"

namespace fmpc {

enum class CsvQuality { kGood = 0, kUncertain = 1, kBad = 2 };

struct CsvSample {
  std::string tag;
  std::int64_t timestamp_us = 0;  // µs UTC
  double value = 0.0;             // engineering units
  CsvQuality quality = CsvQuality::kGood;
};

enum class CsvTimeUnit { kAuto, kSeconds, kMilliseconds, kMicroseconds, kNanoseconds };
enum class CsvQualityCodes { kAuto, kOpcDa, kOpcUa };

struct CsvReadOptions {
  CsvTimeUnit time_unit = CsvTimeUnit::kAuto;
  std::optional<absl::TimeZone> time_zone;  // of date-times written without an offset
  CsvQualityCodes quality_codes = CsvQualityCodes::kAuto;
};

// Command-line spellings: "auto", "s", "ms", "us", "ns"; "UTC", "Z", "+01:00", "-0530", an IANA
// name; "auto", "opc-da", "opc-ua". INVALID_ARGUMENT naming `field` and the choices.
absl::StatusOr<CsvTimeUnit> ParseCsvTimeUnit(absl::string_view text, absl::string_view field);
absl::StatusOr<absl::TimeZone> ParseCsvTimeZone(absl::string_view text, absl::string_view field);
absl::StatusOr<CsvQualityCodes> ParseCsvQualityCodes(absl::string_view text,
                                                     absl::string_view field);

// Parses one long-format data line (no header/comment handling). `where` prefixes errors
// ("f.csv:3").
absl::StatusOr<CsvSample> ParseCsvSampleLine(absl::string_view line, absl::string_view where,
                                             const CsvReadOptions& options = {});

// A file of columns, as `fmpc predict --window-file` and `--plan-file` read it: a header of tag
// names, optionally a timestamp column first (as in a wide file), then one row per sample
// period, oldest first; an empty cell is no value, so columns may differ in length (a window's
// inputs end one period before its outputs). Errors name the line and the column.
struct CsvColumns {
  std::vector<std::string> tags;
  std::vector<std::vector<double>> values;        // per tag, oldest first
  std::optional<std::int64_t> last_timestamp_us;  // of the last row, when there is a time column
};
absl::StatusOr<CsvColumns> ReadCsvColumns(std::istream* in, absl::string_view source_name,
                                          const CsvReadOptions& options = {});

class CsvSampleReader {
 public:
  // `in` must outlive the reader. `source_name` is used in error messages.
  CsvSampleReader(std::istream* in, std::string source_name, CsvReadOptions options = {});

  // Appends up to `max_samples` samples to `out` (cleared first). Returns OK with an empty `out`
  // at end of input; INVALID_ARGUMENT "SOURCE:LINE: field: ..." on a malformed line.
  absl::Status ReadBatch(int max_samples, std::vector<CsvSample>* out);

  bool wide() const { return !columns_.empty(); }
  std::int64_t line_number() const { return line_number_; }
  std::int64_t bytes_read() const { return bytes_read_; }

 private:
  // A wide file's column: a tag's values (quality_column: its quality column, or -1).
  struct Column {
    std::string tag;
    int quality_column = -1;
    bool is_quality = false;
  };
  absl::Status ReadWideHeader(const std::vector<std::string>& fields, absl::string_view where);
  absl::Status ReadWideRow(absl::string_view line, absl::string_view where);

  std::istream* in_;
  std::string source_name_;
  CsvReadOptions options_;
  std::int64_t line_number_ = 0;
  std::int64_t bytes_read_ = 0;
  bool first_content_line_ = true;  // only this line may be a header
  std::vector<Column> columns_;     // wide files only; column 0 is the timestamp
  std::vector<CsvSample> pending_;  // samples of a wide row beyond the last batch's limit
};

}  // namespace fmpc

#endif  // FMPC_CLIENT_CSV_SAMPLES_H_
