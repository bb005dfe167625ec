#include "client/csv_samples.h"

#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "client/timestamp.h"

namespace fmpc {
namespace {

// Splits one CSV line into fields, honouring double quotes. Errors name the line.
absl::StatusOr<std::vector<std::string>> SplitCsv(absl::string_view line,
                                                  absl::string_view where) {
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

absl::StatusOr<CsvQuality> ParseQuality(absl::string_view text, absl::string_view where) {
  const std::string q = absl::AsciiStrToUpper(absl::StripAsciiWhitespace(text));
  if (q.empty() || q == "GOOD" || q == "0") return CsvQuality::kGood;
  if (q == "UNCERTAIN" || q == "1") return CsvQuality::kUncertain;
  if (q == "BAD" || q == "2") return CsvQuality::kBad;
  return absl::InvalidArgumentError(absl::StrCat(
      where, ": quality: expected GOOD, UNCERTAIN, BAD or 0/1/2, got '", text, "'"));
}

}  // namespace

absl::StatusOr<CsvSample> ParseCsvSampleLine(absl::string_view line, absl::string_view where) {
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
  absl::StatusOr<std::int64_t> ts =
      ParseTimestampUs((*fields)[1], absl::StrCat(where, ": timestamp"));
  if (!ts.ok()) return ts.status();
  sample.timestamp_us = *ts;
  const absl::string_view value_text = absl::StripAsciiWhitespace((*fields)[2]);
  if (!absl::SimpleAtod(value_text, &sample.value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": value: expected a number, got '", value_text, "'"));
  }
  if (fields->size() == 4) {
    absl::StatusOr<CsvQuality> quality = ParseQuality((*fields)[3], where);
    if (!quality.ok()) return quality.status();
    sample.quality = *quality;
  }
  if (!std::isfinite(sample.value) && sample.quality != CsvQuality::kBad) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, ": value: must be finite unless quality is BAD, got '", value_text, "'"));
  }
  return sample;
}

CsvSampleReader::CsvSampleReader(std::istream* in, std::string source_name)
    : in_(in), source_name_(std::move(source_name)) {}

absl::Status CsvSampleReader::ReadBatch(int max_samples, std::vector<CsvSample>* out) {
  out->clear();
  std::string line;
  while (static_cast<int>(out->size()) < max_samples && std::getline(*in_, line)) {
    ++line_number_;
    bytes_read_ += static_cast<std::int64_t>(line.size()) + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const absl::string_view trimmed = absl::StripAsciiWhitespace(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    if (first_content_line_) {
      first_content_line_ = false;
      const std::string first = absl::AsciiStrToLower(
          absl::StripAsciiWhitespace(trimmed.substr(0, trimmed.find(','))));
      if (first == "tag" || first == "\"tag\"") continue;
    }
    absl::StatusOr<CsvSample> sample =
        ParseCsvSampleLine(trimmed, absl::StrCat(source_name_, ":", line_number_));
    if (!sample.ok()) return sample.status();
    out->push_back(*std::move(sample));
  }
  if (in_->bad()) {
    return absl::DataLossError(absl::StrCat(source_name_, ":", line_number_, ": read error"));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
