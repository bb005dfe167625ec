#include "client/csv_samples.h"

#include <cmath>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/timestamp.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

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
  CsvSampleReader reader(&in, "x.csv");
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
  CsvSampleReader reader(&in, "x.csv");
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
  CsvSampleReader reader(&in, "x.csv");
  std::vector<CsvSample> batch;
  absl::Status status = reader.ReadBatch(100, &batch);
  ASSERT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << GetParam().text;
  EXPECT_THAT(std::string(status.message()), HasSubstr("x.csv:3: "));
  EXPECT_THAT(std::string(status.message()), HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, CsvSamplesBad,
    ::testing::Values(BadLine{"a,1", "expected 3 or 4 fields"},
                      BadLine{"a,1,2,GOOD,extra", "expected 3 or 4 fields"},
                      BadLine{",1,2", "tag: empty"},
                      BadLine{"a,,2", "timestamp: empty"},
                      BadLine{"a,yesterday,2", "timestamp: expected"},
                      BadLine{"a,2026-12-14T00:00:00,2", "timestamp: expected"},
                      BadLine{"a,-5,2", "timestamp: must be >= 0"},
                      BadLine{"a,1,abc", "value: expected a number"},
                      BadLine{"a,1,", "value: expected a number"},
                      BadLine{"a,1,nan", "value: must be finite unless quality is BAD"},
                      BadLine{"a,1,inf,GOOD", "value: must be finite"},
                      BadLine{"a,1,2,SUPERB", "quality: expected"},
                      BadLine{"\"a,1,2", "unterminated"},
                      BadLine{"\"a\"x,1,2", "text after closing"},
                      BadLine{"a\"b,1,2", "stray"}));

TEST(CsvSamples, HeaderOnlyOnFirstLine) {
  std::istringstream in("a,1,1\ntag,timestamp,value\n");
  CsvSampleReader reader(&in, "x.csv");
  std::vector<CsvSample> batch;
  absl::Status status = reader.ReadBatch(100, &batch);
  EXPECT_THAT(std::string(status.message()), HasSubstr("x.csv:2: timestamp"));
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
