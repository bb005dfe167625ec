#include "client/csv_samples.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "client/timestamp.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

// The format's tests use small integer timestamps, which only an explicit unit makes valid.
CsvReadOptions Micros() {
  CsvReadOptions options;
  options.time_unit = CsvTimeUnit::kMicroseconds;
  return options;
}

TEST(CsvSamples, ReadsHeaderCommentsQuotesAndQualities) {
  std::istringstream in(
      "tag,timestamp,value,quality\n"
      "# a comment\n"
      "\n"
      "T1,1000,1.5\n"
      "\"T,2\",2026-12-14T00:00:00Z,-2e3,bad\r\n"
      "T3 , 3000 , 4 , UNCERTAIN\n"
      "T4,4000,nan,BAD\n"
      "T5,5000,7,\n");
  CsvSampleReader reader(&in, "x.csv", Micros());
  std::vector<CsvSample> batch;
  ASSERT_TRUE(reader.ReadBatch(100, &batch).ok());
  ASSERT_EQ(batch.size(), 5u);
  EXPECT_EQ(batch[0].tag, "T1");
  EXPECT_EQ(batch[0].timestamp_us, 1000);
  EXPECT_EQ(batch[0].value, 1.5);
  EXPECT_EQ(batch[0].quality, CsvQuality::kGood);
  EXPECT_EQ(batch[1].tag, "T,2");
  EXPECT_EQ(batch[1].timestamp_us, 1797206400000000);
  EXPECT_EQ(batch[1].value, -2000.0);
  EXPECT_EQ(batch[1].quality, CsvQuality::kBad);
  EXPECT_EQ(batch[2].tag, "T3");
  EXPECT_EQ(batch[2].quality, CsvQuality::kUncertain);
  EXPECT_TRUE(std::isnan(batch[3].value));
  EXPECT_EQ(batch[4].quality, CsvQuality::kGood);
  ASSERT_TRUE(reader.ReadBatch(100, &batch).ok());
  EXPECT_TRUE(batch.empty());
}

TEST(CsvSamples, BatchesRespectTheLimit) {
  std::istringstream in("a,1,1\na,2,2\na,3,3\n");
  CsvSampleReader reader(&in, "x.csv", Micros());
  std::vector<CsvSample> batch;
  ASSERT_TRUE(reader.ReadBatch(2, &batch).ok());
  EXPECT_EQ(batch.size(), 2u);
  ASSERT_TRUE(reader.ReadBatch(2, &batch).ok());
  ASSERT_EQ(batch.size(), 1u);
  EXPECT_EQ(batch[0].timestamp_us, 3);
}

struct BadLine {
  const char* text;
  const char* message;  // expected substring, after "x.csv:<line>: "
};

class CsvSamplesBad : public ::testing::TestWithParam<BadLine> {};

TEST_P(CsvSamplesBad, MalformedLineIsRejectedWithLineNumberAndField) {
  // The bad line is line 3, after a header and one good line.
  std::istringstream in(std::string("tag,timestamp,value\nok,1,1\n") + GetParam().text + "\n");
  CsvSampleReader reader(&in, "x.csv", Micros());
  std::vector<CsvSample> batch;
  absl::Status status = reader.ReadBatch(100, &batch);
  ASSERT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << GetParam().text;
  EXPECT_THAT(std::string(status.message()), HasSubstr("x.csv:3: "));
  EXPECT_THAT(std::string(status.message()), HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, CsvSamplesBad,
    ::testing::Values(
        BadLine{"a,1", "expected 3 or 4 fields"},
        BadLine{"a,1,2,GOOD,extra", "expected 3 or 4 fields"}, BadLine{",1,2", "tag: empty"},
        BadLine{"a,,2", "timestamp: empty"}, BadLine{"a,yesterday,2", "timestamp: expected"},
        BadLine{"a,2026-12-14T00:00:00,2",
                "timestamp: '2026-12-14T00:00:00' has no UTC offset; give --tz"},
        BadLine{"a,1.5,2", "timestamp: decimals only with s or ms"},
        BadLine{"a,-5,2", "timestamp: must be >= 0"}, BadLine{"a,1,2,300", "quality: expected"},
        BadLine{"a,1,abc", "value: expected a number"}, BadLine{"a,1,", "value: expected a number"},
        BadLine{"a,1,nan", "value: must be finite unless quality is BAD"},
        BadLine{"a,1,inf,GOOD", "value: must be finite"},
        BadLine{"a,1,2,SUPERB", "quality: expected"}, BadLine{"\"a,1,2", "unterminated"},
        BadLine{"\"a\"x,1,2", "text after closing"}, BadLine{"a\"b,1,2", "stray"}));

TEST(CsvSamples, HeaderOnlyOnFirstLine) {
  std::istringstream in("a,1,1\ntag,timestamp,value\n");
  CsvSampleReader reader(&in, "x.csv", Micros());
  std::vector<CsvSample> batch;
  absl::Status status = reader.ReadBatch(100, &batch);
  EXPECT_THAT(std::string(status.message()), HasSubstr("x.csv:2: timestamp"));
}

// Everything one ReadBatch call gives, or the error.
absl::StatusOr<std::vector<CsvSample>> ReadAll(const std::string& text,
                                               const CsvReadOptions& options = {}) {
  std::istringstream in(text);
  CsvSampleReader reader(&in, "export.csv", options);
  std::vector<CsvSample> all;
  std::vector<CsvSample> batch;
  do {
    absl::Status s = reader.ReadBatch(2, &batch);  // small batches: wide rows span two
    if (!s.ok()) return s;
    all.insert(all.end(), batch.begin(), batch.end());
  } while (!batch.empty());
  return all;
}

constexpr std::int64_t k20261220T140000Z = 1797775200000000;  // 2026-12-20T14:00:00Z, µs

TEST(CsvImport, WideFileWithHeaderAndQualityColumns) {
  absl::StatusOr<std::vector<CsvSample>> got = ReadAll(
      "Timestamp,TI-201,HIC-201.OP,TI-201 Quality\n"
      "2026-12-20T14:00:00Z,41.5,55,192\n"
      "2026-12-20T14:00:10Z,,56,\n"  // an empty cell is no sample
      "2026-12-20T14:00:20Z,nan,57,Bad\n");
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_EQ(got->size(), 5u);
  EXPECT_EQ((*got)[0].tag, "TI-201");
  EXPECT_EQ((*got)[0].timestamp_us, k20261220T140000Z);
  EXPECT_EQ((*got)[0].value, 41.5);
  EXPECT_EQ((*got)[0].quality, CsvQuality::kGood);
  EXPECT_EQ((*got)[1].tag, "HIC-201.OP");
  EXPECT_EQ((*got)[1].value, 55.0);
  EXPECT_EQ((*got)[2].tag, "HIC-201.OP");
  EXPECT_EQ((*got)[2].timestamp_us, k20261220T140000Z + 10'000'000);
  EXPECT_EQ((*got)[3].tag, "TI-201");
  EXPECT_TRUE(std::isnan((*got)[3].value));
  EXPECT_EQ((*got)[3].quality, CsvQuality::kBad);

  absl::StatusOr<std::vector<CsvSample>> short_row = ReadAll("time,a,b\n2026-12-20T14:00:00Z,1\n");
  EXPECT_THAT(std::string(short_row.status().message()),
              HasSubstr("export.csv:2: expected 3 fields as in the header, got 2"));
  absl::StatusOr<std::vector<CsvSample>> bad_cell =
      ReadAll("time,a,b\n2026-12-20T14:00:00Z,1,I/O Timeout\n");
  EXPECT_THAT(std::string(bad_cell.status().message()),
              HasSubstr("export.csv:2: column 3 (b): expected a number, got 'I/O Timeout'"));
  EXPECT_THAT(std::string(ReadAll("time,a,a\n").status().message()),
              HasSubstr("export.csv:1: column 3: 'a' appears twice"));
  EXPECT_THAT(std::string(ReadAll("time,a,b.quality\n").status().message()),
              HasSubstr("column 3: quality column of 'b', but no column of that tag"));
}

TEST(CsvImport, ByteOrderMarkIsSkipped) {
  absl::StatusOr<std::vector<CsvSample>> wide =
      ReadAll("\xEF\xBB\xBFtimestamp,TI-201\n2026-12-20T14:00:00Z,40\n");
  ASSERT_TRUE(wide.ok()) << wide.status();
  ASSERT_EQ(wide->size(), 1u);
  EXPECT_EQ((*wide)[0].tag, "TI-201");
  absl::StatusOr<std::vector<CsvSample>> long_form =
      ReadAll("\xEF\xBB\xBFtag,timestamp,value\nTI-201,2026-12-20T14:00:00Z,40\n");
  ASSERT_TRUE(long_form.ok()) << long_form.status();
  EXPECT_EQ(long_form->size(), 1u);
}

TEST(CsvImport, LocalTimesNeedATimeZone) {
  const std::string file = "tag,timestamp,value\nTI-201,2026-12-20 14:00:00,40\n";
  EXPECT_THAT(std::string(ReadAll(file).status().message()),
              HasSubstr("export.csv:2: timestamp: '2026-12-20 14:00:00' has no UTC offset; "
                        "give --tz"));
  CsvReadOptions options;
  options.time_zone = *ParseCsvTimeZone("UTC", "--tz");
  EXPECT_EQ((*ReadAll(file, options))[0].timestamp_us, k20261220T140000Z);
  options.time_zone = *ParseCsvTimeZone("+01:00", "--tz");
  EXPECT_EQ((*ReadAll(file, options))[0].timestamp_us, k20261220T140000Z - 3'600'000'000);
  options.time_zone = *ParseCsvTimeZone("Europe/Berlin", "--tz");  // CET in December
  EXPECT_EQ((*ReadAll(file, options))[0].timestamp_us, k20261220T140000Z - 3'600'000'000);
  EXPECT_EQ(
      (*ReadAll("tag,timestamp,value\nT,2026-12-20 14:00:00.25,1\n", options))[0].timestamp_us,
      k20261220T140000Z - 3'600'000'000 + 250'000);
  // An offset in the file wins over --tz.
  EXPECT_EQ((*ReadAll("tag,timestamp,value\nT,2026-12-20 14:00:00Z,1\n", options))[0].timestamp_us,
            k20261220T140000Z);
  // Europe/Berlin skips 02:00–03:00 on 2026-03-29 and repeats 02:00–03:00 on 2026-10-25.
  EXPECT_THAT(
      std::string(
          ReadAll("tag,timestamp,value\nT,2026-03-29 02:30:00,1\n", options).status().message()),
      HasSubstr("export.csv:2: timestamp: '2026-03-29 02:30:00' is skipped by a "
                "daylight-saving change in Europe/Berlin"));
  EXPECT_THAT(
      std::string(
          ReadAll("tag,timestamp,value\nT,2026-10-25 02:30:00,1\n", options).status().message()),
      HasSubstr("is repeated by a daylight-saving change"));
  EXPECT_THAT(std::string(ParseCsvTimeZone("Mars/Olympus", "--tz").status().message()),
              HasSubstr("--tz: expected UTC, an offset like +01:00 or a zone"));
}

TEST(CsvImport, AmbiguousTimeUnitIsRefusedUnlessGiven) {
  // By magnitude the units do not overlap for dates in 1990–2100.
  const std::int64_t s = k20261220T140000Z / 1'000'000;
  for (const auto& [text, unit] : std::vector<std::pair<std::string, const char*>>{
           {std::to_string(s), "s"},
           {std::to_string(s * 1000), "ms"},
           {std::to_string(s * 1'000'000), "us"},
           {std::to_string(s * 1'000'000'000), "ns"}}) {
    absl::StatusOr<std::vector<CsvSample>> got = ReadAll("T," + text + ",1\n");
    ASSERT_TRUE(got.ok()) << unit << ": " << got.status();
    EXPECT_EQ((*got)[0].timestamp_us, k20261220T140000Z) << unit;
  }
  EXPECT_EQ((*ReadAll("T," + std::to_string(s) + ".25,1\n"))[0].timestamp_us,
            k20261220T140000Z + 250'000);
  // A number that is no date in any unit: refused, naming the line, unless the unit is given.
  absl::StatusOr<std::vector<CsvSample>> ambiguous = ReadAll("tag,timestamp,value\nT,1000,1\n");
  EXPECT_EQ(ambiguous.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(ambiguous.status().message()),
              HasSubstr("export.csv:2: timestamp: the unit of 1000 is ambiguous"));
  EXPECT_THAT(std::string(ambiguous.status().message()), HasSubstr("--time-unit s|ms|us|ns"));
  CsvReadOptions seconds;
  seconds.time_unit = *ParseCsvTimeUnit("s", "--time-unit");
  EXPECT_EQ((*ReadAll("T,1000,1\n", seconds))[0].timestamp_us, 1'000'000'000);
  seconds.time_unit = *ParseCsvTimeUnit("ns", "--time-unit");
  EXPECT_EQ((*ReadAll("T,1000,1\n", seconds))[0].timestamp_us, 1);
  EXPECT_THAT(std::string(ParseCsvTimeUnit("h", "--time-unit").status().message()),
              HasSubstr("--time-unit: expected auto, s, ms, us or ns"));
}

TEST(CsvImport, OpcQualityCodes) {
  auto quality = [](const std::string& q, CsvQualityCodes codes = CsvQualityCodes::kAuto) {
    CsvReadOptions options;
    options.quality_codes = codes;
    absl::StatusOr<std::vector<CsvSample>> got =
        ReadAll("T,2026-12-20T14:00:00Z,1," + q + "\n", options);
    EXPECT_TRUE(got.ok()) << q << ": " << got.status();
    return got.ok() && !got->empty() ? (*got)[0].quality : CsvQuality::kGood;
  };
  EXPECT_EQ(quality("192"), CsvQuality::kGood);      // OPC DA good
  EXPECT_EQ(quality("216"), CsvQuality::kGood);      // OPC DA good, local override
  EXPECT_EQ(quality("84"), CsvQuality::kUncertain);  // OPC DA uncertain, EU exceeded
  EXPECT_EQ(quality("24"), CsvQuality::kBad);        // OPC DA bad, comm failure
  EXPECT_EQ(quality("0"), CsvQuality::kGood);        // this format's own 0/1/2
  EXPECT_EQ(quality("0", CsvQualityCodes::kOpcDa), CsvQuality::kBad);
  EXPECT_EQ(quality("0x80000000"), CsvQuality::kBad);  // OPC UA Bad
  EXPECT_EQ(quality("0x408F0000"), CsvQuality::kUncertain);
  EXPECT_EQ(quality("2156134400"), CsvQuality::kBad);  // 0x80840000, decimal
  EXPECT_EQ(quality("0", CsvQualityCodes::kOpcUa), CsvQuality::kGood);
  EXPECT_EQ(quality("Bad_SensorFailure"), CsvQuality::kBad);
  EXPECT_EQ(quality("GoodLocalOverride"), CsvQuality::kGood);
  EXPECT_EQ(quality("uncertain_lastusablevalue"), CsvQuality::kUncertain);
  absl::StatusOr<std::vector<CsvSample>> neither = ReadAll("T,2026-12-20T14:00:00Z,1,300\n");
  EXPECT_THAT(std::string(neither.status().message()),
              HasSubstr("export.csv:1: quality: expected"));
}

TEST(Timestamp, ParsesMicrosAndRfc3339AndFormatsBack) {
  EXPECT_EQ(*ParseTimestampUs("0"), 0);
  EXPECT_EQ(*ParseTimestampUs("1970-01-01T00:00:01.5Z"), 1500000);
  EXPECT_EQ(*ParseTimestampUs("1970-01-01T01:00:00+01:00"), 0);
  EXPECT_EQ(FormatTimestampUs(1500000), "1970-01-01T00:00:01.500000Z");
  EXPECT_EQ(*ParseTimestampUs(FormatTimestampUs(1797206400000123)), 1797206400000123);
  absl::StatusOr<std::int64_t> bad = ParseTimestampUs("12:00", "--from");
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("--from: expected"));
}

TEST(Timestamp, RelativeTimesCountBackFromNow) {
  const std::int64_t now = 1797206400000000;
  EXPECT_EQ(*ParseTimeArgUs("now", "--from", now), now);
  EXPECT_EQ(*ParseTimeArgUs("-90s", "--from", now), now - 90'000'000);
  EXPECT_EQ(*ParseTimeArgUs("-15m", "--from", now), now - 900'000'000);
  EXPECT_EQ(*ParseTimeArgUs("-1.5h", "--from", now), now - 5'400'000'000);
  EXPECT_EQ(*ParseTimeArgUs("-2d", "--from", now), now - 172'800'000'000);
  EXPECT_EQ(*ParseTimeArgUs("1970-01-01T00:00:01Z", "--from", now), 1'000'000);
  for (const char* bad : {"-1w", "-h", "-0s", "--1h", "-1e12d"}) {
    absl::StatusOr<std::int64_t> t = ParseTimeArgUs(bad, "--from", now);
    EXPECT_FALSE(t.ok()) << bad;
    EXPECT_THAT(std::string(t.status().message()), HasSubstr("--from: expected")) << bad;
  }
}

}  // namespace
}  // namespace fmpc
