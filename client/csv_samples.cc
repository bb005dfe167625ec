#include "client/csv_samples.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/civil_time.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

// Splits one CSV line into fields, honouring double quotes. Errors name the line.
absl::StatusOr<std::vector<std::string>> SplitCsv(absl::string_view line, absl::string_view where) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  bool was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') {
          fields.back().push_back('"');
          ++i;
        } else {
          quoted = false;
        }
      } else {
        fields.back().push_back(c);
      }
    } else if (c == '"') {
      if (!absl::StripAsciiWhitespace(fields.back()).empty() || was_quoted) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": field ", fields.size(), ": stray '\"' inside a field"));
      }
      fields.back().clear();
      quoted = true;
      was_quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
      was_quoted = false;
    } else if (was_quoted && c != ' ' && c != '\t') {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": field ", fields.size(), ": text after closing '\"'"));
    } else if (!was_quoted) {
      fields.back().push_back(c);
    }
  }
  if (quoted) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": unterminated '\"'"));
  }
  return fields;
}

CsvQuality FromOpcDa(std::uint32_t q) {
  if ((q & 0xC0) == 0xC0) return CsvQuality::kGood;
  return (q & 0xC0) == 0x40 ? CsvQuality::kUncertain : CsvQuality::kBad;
}

CsvQuality FromOpcUa(std::uint32_t status) {
  const std::uint32_t severity = status >> 30;  // 0 good, 1 uncertain, 2 and 3 bad
  return severity == 0   ? CsvQuality::kGood
         : severity == 1 ? CsvQuality::kUncertain
                         : CsvQuality::kBad;
}

absl::StatusOr<CsvQuality> ParseQuality(absl::string_view text, CsvQualityCodes codes,
                                        absl::string_view where) {
  const std::string q = absl::AsciiStrToUpper(absl::StripAsciiWhitespace(text));
  if (q.empty()) return CsvQuality::kGood;
  if (absl::StartsWith(q, "GOOD")) return CsvQuality::kGood;
  if (absl::StartsWith(q, "UNCERTAIN")) return CsvQuality::kUncertain;
  if (absl::StartsWith(q, "BAD")) return CsvQuality::kBad;
  std::uint64_t n = 0;
  const bool hex = absl::StartsWith(q, "0X");
  const bool parsed = hex ? absl::SimpleHexAtoi(q.substr(2), &n) : absl::SimpleAtoi(q, &n);
  if (parsed && n <= 0xFFFFFFFFu) {
    const auto code = static_cast<std::uint32_t>(n);
    if (hex || codes == CsvQualityCodes::kOpcUa) return FromOpcUa(code);
    if (codes == CsvQualityCodes::kOpcDa && n <= 255) return FromOpcDa(code);
    if (codes == CsvQualityCodes::kAuto) {
      if (n <= 2) return static_cast<CsvQuality>(n);
      if (n <= 255) return FromOpcDa(code);
      if (n >= (1u << 30)) return FromOpcUa(code);
    }
  }
  return absl::InvalidArgumentError(absl::StrCat(
      where,
      ": quality: expected GOOD, UNCERTAIN, BAD, 0/1/2, an OPC DA quality (3-255) or an "
      "OPC UA status code (0x..., or >= 2^30), got '",
      absl::ClippedSubstr(absl::StripAsciiWhitespace(text), 0, 64), "'"));
}

// µs of `digits` read as a decimal fraction of `unit_us` (rounded to the nearest µs).
std::int64_t FractionUs(absl::string_view digits, std::int64_t unit_us) {
  long double fraction = 0.0L;
  long double scale = 0.1L;
  for (char c : digits.substr(0, 12)) {
    fraction += scale * (c - '0');
    scale /= 10.0L;
  }
  return static_cast<std::int64_t>(std::llround(fraction * static_cast<long double>(unit_us)));
}

// The one unit under which `seconds_or_more` (the integer part) is a date in 1990–2100.
std::optional<CsvTimeUnit> PlausibleUnit(std::int64_t v) {
  constexpr std::int64_t kFrom = 631'152'000;  // 1990-01-01T00:00:00Z, s
  constexpr std::int64_t kTo = 4'102'444'800;  // 2100-01-01T00:00:00Z, s
  constexpr std::array<std::pair<CsvTimeUnit, std::int64_t>, 4> kUnits = {{
      {CsvTimeUnit::kSeconds, 1},
      {CsvTimeUnit::kMilliseconds, 1'000},
      {CsvTimeUnit::kMicroseconds, 1'000'000},
      {CsvTimeUnit::kNanoseconds, 1'000'000'000},
  }};
  for (const auto& [unit, per_second] : kUnits) {
    if (v >= kFrom * per_second && v < kTo * per_second) return unit;
  }
  return std::nullopt;
}

// A number of s, ms, µs or ns since the epoch; decimals only for s and ms.
absl::StatusOr<std::int64_t> NumericTimestampUs(absl::string_view text, CsvTimeUnit unit,
                                                absl::string_view where) {
  const std::size_t dot = text.find('.');
  const absl::string_view whole = text.substr(0, dot);
  const absl::string_view fraction = dot == absl::string_view::npos ? "" : text.substr(dot + 1);
  std::int64_t v = 0;
  if (!absl::SimpleAtoi(whole, &v) || v < 0) {
    return absl::InvalidArgumentError(absl::StrCat(where,
                                                   ": timestamp: must be >= 0 (since "
                                                   "1970-01-01Z), got '",
                                                   absl::ClippedSubstr(text, 0, 64), "'"));
  }
  if (unit == CsvTimeUnit::kAuto) {
    std::optional<CsvTimeUnit> plausible = PlausibleUnit(v);
    if (!plausible.has_value()) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": timestamp: the unit of ", absl::ClippedSubstr(text, 0, 64),
          " is ambiguous (as s, ms, us or ns since 1970 it is no date in 1990-2100); give "
          "--time-unit s|ms|us|ns"));
    }
    unit = *plausible;
  }
  const std::int64_t per_unit_us = unit == CsvTimeUnit::kSeconds        ? 1'000'000
                                   : unit == CsvTimeUnit::kMilliseconds ? 1'000
                                                                        : 1;
  if (!fraction.empty() && per_unit_us == 1) {
    return absl::InvalidArgumentError(absl::StrCat(where,
                                                   ": timestamp: decimals only with s or ms, got '",
                                                   absl::ClippedSubstr(text, 0, 64), "'"));
  }
  if (unit == CsvTimeUnit::kNanoseconds) return v / 1000;
  if (v > std::numeric_limits<std::int64_t>::max() / per_unit_us - 1) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": timestamp: out of range: '", absl::ClippedSubstr(text, 0, 64), "'"));
  }
  return v * per_unit_us + FractionUs(fraction, per_unit_us);
}

// "YYYY-MM-DD[T ]HH:MM:SS[.f]" with an offset, or without one in `zone`.
absl::StatusOr<std::int64_t> DateTimeUs(absl::string_view text,
                                        const std::optional<absl::TimeZone>& zone,
                                        absl::string_view where) {
  std::string s(text);
  if (s.size() > 10 && s[10] == ' ') s[10] = 'T';
  absl::Time time;
  std::string error;
  if (!absl::ParseTime(absl::RFC3339_full, s, &time, &error)) {
    absl::Time as_utc;
    if (!absl::ParseTime("%Y-%m-%d%ET%H:%M:%E*S", s, absl::UTCTimeZone(), &as_utc, &error)) {
      return absl::InvalidArgumentError(
          absl::StrCat(where,
                       ": timestamp: expected a date-time like 2026-12-20T14:00:00Z or a number of "
                       "s/ms/us/ns since 1970, got '",
                       absl::ClippedSubstr(text, 0, 64), "'"));
    }
    if (!zone.has_value()) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": timestamp: '", absl::ClippedSubstr(text, 0, 64),
          "' has no UTC offset; give --tz (UTC, +01:00 or a zone like Europe/Berlin)"));
    }
    const absl::CivilSecond civil = absl::ToCivilSecond(as_utc, absl::UTCTimeZone());
    const absl::Duration sub_second = as_utc - absl::FromCivil(civil, absl::UTCTimeZone());
    const absl::TimeZone::TimeInfo info = zone->At(civil);
    if (info.kind != absl::TimeZone::TimeInfo::UNIQUE) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": timestamp: '", absl::ClippedSubstr(text, 0, 64), "' is ",
          info.kind == absl::TimeZone::TimeInfo::SKIPPED ? "skipped" : "repeated",
          " by a daylight-saving change in ", zone->name(), "; export with an offset or in UTC"));
    }
    time = info.pre + sub_second;
  }
  const std::int64_t us = absl::ToUnixMicros(time);
  if (us < 0) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": timestamp: before 1970-01-01Z: '",
                                                   absl::ClippedSubstr(text, 0, 64), "'"));
  }
  return us;
}

absl::StatusOr<std::int64_t> ParseCsvTimestamp(absl::string_view text,
                                               const CsvReadOptions& options,
                                               absl::string_view where) {
  const absl::string_view t = absl::StripAsciiWhitespace(text);
  if (t.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": timestamp: empty"));
  // A number (NumericTimestampUs refuses a negative one), or else a date-time.
  const size_t digits_from = t.front() == '-' ? 1 : 0;
  const bool numeric = t.size() > digits_from && t[digits_from] != '.' &&
                       t.find('.') == t.rfind('.') &&
                       t.find_first_not_of("0123456789.", digits_from) == absl::string_view::npos;
  if (numeric) return NumericTimestampUs(t, options.time_unit, where);
  return DateTimeUs(t, options.time_zone, where);
}

// A value in engineering units; `field` names it in errors ("value", "column 3 (TI-201)").
absl::StatusOr<double> ParseValue(absl::string_view text, CsvQuality quality,
                                  absl::string_view where, absl::string_view field) {
  const absl::string_view t = absl::StripAsciiWhitespace(text);
  double value = 0.0;
  if (!absl::SimpleAtod(t, &value)) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", field, ": expected a number, got '",
                                                   absl::ClippedSubstr(t, 0, 64), "'"));
  }
  if (!std::isfinite(value) && quality != CsvQuality::kBad) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": ", field, ": must be finite unless quality is BAD, got '", t, "'"));
  }
  return value;
}

bool IsTimeColumn(absl::string_view name) {
  const std::string n = absl::AsciiStrToLower(absl::StripAsciiWhitespace(name));
  return n == "timestamp" || n == "time" || n == "date" || n == "datetime" || n == "date/time" ||
         n == "time stamp" || n == "ts";
}

// The tag a quality column belongs to ("TI-1.quality", "TI-1 Quality"), or "".
std::string QualityColumnTag(absl::string_view name) {
  const std::string lower = absl::AsciiStrToLower(name);
  for (absl::string_view suffix : {".quality", " quality"}) {
    if (absl::EndsWith(lower, suffix) && name.size() > suffix.size()) {
      return std::string(absl::StripAsciiWhitespace(name.substr(0, name.size() - suffix.size())));
    }
  }
  return "";
}

// The next line that holds data: the UTF-8 byte-order mark of the first line, the CR of CRLF,
// surrounding blanks, blank lines and '#' comments are dropped; `*content` views into `*line`.
// False at the end of input. `line_number` and `bytes` count every line read.
bool NextContentLine(std::istream* in, std::int64_t* line_number, std::int64_t* bytes,
                     std::string* line, absl::string_view* content) {
  while (std::getline(*in, *line)) {
    ++*line_number;
    *bytes += static_cast<std::int64_t>(line->size()) + 1;
    if (*line_number == 1 && absl::StartsWith(*line, "\xEF\xBB\xBF")) line->erase(0, 3);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    *content = absl::StripAsciiWhitespace(*line);
    if (!content->empty() && (*content)[0] != '#') return true;
  }
  return false;
}

}  // namespace

absl::StatusOr<CsvTimeUnit> ParseCsvTimeUnit(absl::string_view text, absl::string_view field) {
  const std::string t = absl::AsciiStrToLower(absl::StripAsciiWhitespace(text));
  if (t == "auto") return CsvTimeUnit::kAuto;
  if (t == "s") return CsvTimeUnit::kSeconds;
  if (t == "ms") return CsvTimeUnit::kMilliseconds;
  if (t == "us" || t == "µs") return CsvTimeUnit::kMicroseconds;
  if (t == "ns") return CsvTimeUnit::kNanoseconds;
  return absl::InvalidArgumentError(absl::StrCat(field, ": expected auto, s, ms, us or ns, got '",
                                                 absl::ClippedSubstr(text, 0, 64), "'"));
}

absl::StatusOr<absl::TimeZone> ParseCsvTimeZone(absl::string_view text, absl::string_view field) {
  const std::string t(absl::StripAsciiWhitespace(text));
  if (t == "UTC" || t == "utc" || t == "Z" || t == "z") return absl::UTCTimeZone();
  if (!t.empty() && (t[0] == '+' || t[0] == '-')) {
    absl::Time parsed;
    std::string error;
    // An offset as RFC 3339 writes it, read off a fixed instant.
    if (absl::ParseTime("%Ez", t, &parsed, &error) || absl::ParseTime("%z", t, &parsed, &error)) {
      const absl::Duration offset = absl::UnixEpoch() - parsed;
      return absl::FixedTimeZone(static_cast<int>(absl::ToInt64Seconds(offset)));
    }
  } else {
    absl::TimeZone zone;
    if (!t.empty() && absl::LoadTimeZone(t, &zone)) return zone;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      field, ": expected UTC, an offset like +01:00 or a zone like Europe/Berlin, got '",
      absl::ClippedSubstr(text, 0, 64), "'"));
}

absl::StatusOr<CsvQualityCodes> ParseCsvQualityCodes(absl::string_view text,
                                                     absl::string_view field) {
  const std::string t = absl::AsciiStrToLower(absl::StripAsciiWhitespace(text));
  if (t == "auto") return CsvQualityCodes::kAuto;
  if (t == "opc-da") return CsvQualityCodes::kOpcDa;
  if (t == "opc-ua") return CsvQualityCodes::kOpcUa;
  return absl::InvalidArgumentError(absl::StrCat(field, ": expected auto, opc-da or opc-ua, got '",
                                                 absl::ClippedSubstr(text, 0, 64), "'"));
}

absl::StatusOr<CsvSample> ParseCsvSampleLine(absl::string_view line, absl::string_view where,
                                             const CsvReadOptions& options) {
  absl::StatusOr<std::vector<std::string>> fields = SplitCsv(line, where);
  if (!fields.ok()) return fields.status();
  if (fields->size() < 3 || fields->size() > 4) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, ": expected 3 or 4 fields (tag,timestamp,value[,quality]), got ", fields->size()));
  }
  CsvSample sample;
  sample.tag = std::string(absl::StripAsciiWhitespace((*fields)[0]));
  if (sample.tag.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": tag: empty"));
  }
  absl::StatusOr<std::int64_t> ts = ParseCsvTimestamp((*fields)[1], options, where);
  if (!ts.ok()) return ts.status();
  sample.timestamp_us = *ts;
  if (fields->size() == 4) {
    absl::StatusOr<CsvQuality> quality = ParseQuality((*fields)[3], options.quality_codes, where);
    if (!quality.ok()) return quality.status();
    sample.quality = *quality;
  }
  absl::StatusOr<double> value = ParseValue((*fields)[2], sample.quality, where, "value");
  if (!value.ok()) return value.status();
  sample.value = *value;
  return sample;
}

absl::StatusOr<CsvColumns> ReadCsvColumns(std::istream* in, absl::string_view source_name,
                                          const CsvReadOptions& options) {
  CsvColumns out;
  bool timed = false;
  std::string line;
  absl::string_view trimmed;
  std::int64_t number = 0;
  std::int64_t bytes = 0;
  while (NextContentLine(in, &number, &bytes, &line, &trimmed)) {
    const std::string where = absl::StrCat(source_name, ":", number);
    FMPC_ASSIGN_OR_RETURN(std::vector<std::string> fields, SplitCsv(trimmed, where));
    if (out.tags.empty()) {
      timed = IsTimeColumn(fields[0]);
      for (std::size_t j = timed ? 1 : 0; j < fields.size(); ++j) {
        out.tags.emplace_back(absl::StripAsciiWhitespace(fields[j]));
        if (out.tags.back().empty()) {
          return absl::InvalidArgumentError(absl::StrCat(where, ": column ", j + 1, ": empty tag"));
        }
      }
      out.values.resize(out.tags.size());
      if (out.tags.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": no tags"));
      continue;
    }
    const std::size_t first = timed ? 1 : 0;
    if (fields.size() != out.tags.size() + first) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected ", out.tags.size() + first,
                                                     " fields as in the header, got ",
                                                     fields.size()));
    }
    if (timed) {
      FMPC_ASSIGN_OR_RETURN(out.last_timestamp_us, ParseCsvTimestamp(fields[0], options, where));
    }
    for (std::size_t j = 0; j < out.tags.size(); ++j) {
      if (absl::StripAsciiWhitespace(fields[j + first]).empty()) continue;
      FMPC_ASSIGN_OR_RETURN(
          double value, ParseValue(fields[j + first], CsvQuality::kGood, where,
                                   absl::StrCat("column ", j + first + 1, " (", out.tags[j], ")")));
      out.values[j].push_back(value);
    }
  }
  if (out.tags.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(source_name, ": no header line with tags"));
  }
  return out;
}

CsvSampleReader::CsvSampleReader(std::istream* in, std::string source_name, CsvReadOptions options)
    : in_(in), source_name_(std::move(source_name)), options_(options) {}

absl::Status CsvSampleReader::ReadWideHeader(const std::vector<std::string>& fields,
                                             absl::string_view where) {
  columns_.assign(fields.size(), Column{});
  for (std::size_t j = 1; j < fields.size(); ++j) {
    const std::string name(absl::StripAsciiWhitespace(fields[j]));
    std::string owner = QualityColumnTag(name);
    columns_[j].is_quality = !owner.empty();
    columns_[j].tag = columns_[j].is_quality ? owner : name;
    if (columns_[j].tag.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": column ", j + 1, ": empty tag name"));
    }
  }
  for (std::size_t j = 1; j < columns_.size(); ++j) {
    for (std::size_t i = 1; i < columns_.size(); ++i) {
      if (i == j || columns_[i].is_quality != columns_[j].is_quality ||
          columns_[i].tag != columns_[j].tag) {
        continue;
      }
      return absl::InvalidArgumentError(absl::StrCat(where, ": column ", std::max(i, j) + 1, ": '",
                                                     columns_[j].tag, "' appears twice"));
    }
    if (!columns_[j].is_quality) continue;
    bool found = false;
    for (std::size_t i = 1; i < columns_.size(); ++i) {
      if (columns_[i].is_quality || columns_[i].tag != columns_[j].tag) continue;
      columns_[i].quality_column = static_cast<int>(j);
      found = true;
    }
    if (!found) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": column ", j + 1,
                                                     ": quality column of '", columns_[j].tag,
                                                     "', but no column of that tag"));
    }
  }
  return absl::OkStatus();
}

absl::Status CsvSampleReader::ReadWideRow(absl::string_view line, absl::string_view where) {
  absl::StatusOr<std::vector<std::string>> fields = SplitCsv(line, where);
  if (!fields.ok()) return fields.status();
  if (fields->size() != columns_.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, ": expected ", columns_.size(), " fields as in the header, got ", fields->size()));
  }
  absl::StatusOr<std::int64_t> ts = ParseCsvTimestamp((*fields)[0], options_, where);
  if (!ts.ok()) return ts.status();
  for (std::size_t j = 1; j < columns_.size(); ++j) {
    const Column& column = columns_[j];
    if (column.is_quality || absl::StripAsciiWhitespace((*fields)[j]).empty()) continue;
    CsvQuality quality = CsvQuality::kGood;
    if (column.quality_column >= 0) {
      absl::StatusOr<CsvQuality> q = ParseQuality(
          (*fields)[static_cast<std::size_t>(column.quality_column)], options_.quality_codes,
          absl::StrCat(where, ": column ", column.quality_column + 1));
      if (!q.ok()) return q.status();
      quality = *q;
    }
    absl::StatusOr<double> value = ParseValue(
        (*fields)[j], quality, where, absl::StrCat("column ", j + 1, " (", column.tag, ")"));
    if (!value.ok()) return value.status();
    pending_.push_back(CsvSample{column.tag, *ts, *value, quality});
  }
  return absl::OkStatus();
}

absl::Status CsvSampleReader::ReadBatch(int max_samples, std::vector<CsvSample>* out) {
  out->clear();
  auto drain = [&] {
    std::size_t n = 0;
    while (n < pending_.size() && static_cast<int>(out->size()) < max_samples) {
      out->push_back(std::move(pending_[n++]));
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
  };
  drain();
  std::string line;
  absl::string_view trimmed;
  while (static_cast<int>(out->size()) < max_samples &&
         NextContentLine(in_, &line_number_, &bytes_read_, &line, &trimmed)) {
    const std::string where = absl::StrCat(source_name_, ":", line_number_);
    if (first_content_line_) {
      first_content_line_ = false;
      absl::StatusOr<std::vector<std::string>> fields = SplitCsv(trimmed, where);
      if (!fields.ok()) return fields.status();
      const std::string first = absl::AsciiStrToLower(absl::StripAsciiWhitespace((*fields)[0]));
      if (first == "tag") continue;
      if (IsTimeColumn(first)) {
        if (fields->size() < 2) {
          return absl::InvalidArgumentError(absl::StrCat(where, ": a wide header needs tags"));
        }
        FMPC_RETURN_IF_ERROR(ReadWideHeader(*fields, where));
        continue;
      }
    }
    if (wide()) {
      FMPC_RETURN_IF_ERROR(ReadWideRow(trimmed, where));
      drain();
      continue;
    }
    absl::StatusOr<CsvSample> sample = ParseCsvSampleLine(trimmed, where, options_);
    if (!sample.ok()) return sample.status();
    out->push_back(*std::move(sample));
  }
  if (in_->bad()) {
    return absl::DataLossError(absl::StrCat(source_name_, ":", line_number_, ": read error"));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
