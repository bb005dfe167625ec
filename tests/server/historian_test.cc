#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::TestConfig;
using ::fmpc::testing::TestServer;
using ::testing::HasSubstr;

fmpc::v1::IngestBatch Batch(const std::string& tag, int64_t t0, int n, double v0) {
  fmpc::v1::IngestBatch batch;
  for (int i = 0; i < n; ++i) {
    fmpc::v1::Sample* s = batch.add_samples();
    s->set_tag(tag);
    s->set_timestamp_us(t0 + i * 1000);
    s->set_value(v0 + i);
  }
  return batch;
}

TEST(Historian, IngestedSamplesAreCountedAndReadBack) {
  ::fmpc::testing::TempDir dir;
  TestServer server(TestConfig(dir.path(), false));
  auto c = server.Connect("");
  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(*c, {Batch("TI-1", 0, 100, 0.0), Batch("TI-1", 100000, 50, 100.0)});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->batches(), 2);
  EXPECT_EQ(r->samples(), 150);
  EXPECT_EQ(r->accepted(), 150);
  EXPECT_EQ(r->rejected(), 0);

  fmpc::v1::QueryRequest q;
  q.add_tags("TI-1");
  fmpc::v1::QueryResponse qr;
  ASSERT_TRUE(CallUnary(*c, c->historian(), &fmpc::v1::Historian::Stub::Query, q, &qr).ok());
  ASSERT_EQ(qr.series_size(), 1);
  ASSERT_EQ(qr.series(0).points_size(), 150);
  EXPECT_EQ(qr.series(0).points(149).value(), 149.0);

  fmpc::v1::ListTagsResponse tags;
  ASSERT_TRUE(CallUnary(*c, c->historian(), &fmpc::v1::Historian::Stub::ListTags,
                        fmpc::v1::ListTagsRequest(), &tags)
                  .ok());
  ASSERT_EQ(tags.tags_size(), 1);
  EXPECT_EQ(tags.tags(0).name(), "TI-1");
  EXPECT_EQ(tags.tags(0).last_timestamp_us(), 149000);
}

TEST(Historian, DuplicatesFollowThePolicyAndInvalidSamplesAreReportedByIndex) {
  ::fmpc::testing::TempDir dir;
  TestServer server(TestConfig(dir.path(), false));
  auto c = server.Connect("");
  fmpc::v1::IngestBatch first = Batch("A", 0, 3, 1.0);
  fmpc::v1::IngestBatch replace = Batch("A", 0, 1, 10.0);  // same key as first[0]
  fmpc::v1::IngestBatch keep = Batch("A", 1000, 1, 20.0);  // same key as first[1]
  keep.set_duplicate_policy(fmpc::v1::DUPLICATE_POLICY_KEEP_FIRST);
  fmpc::v1::IngestBatch bad = Batch("A", 50000, 2, 0.0);
  bad.mutable_samples(1)->set_value(std::numeric_limits<double>::quiet_NaN());
  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(*c, {first, replace, keep, bad});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->samples(), 7);
  EXPECT_EQ(r->accepted(), 4);
  EXPECT_EQ(r->replaced(), 1);
  EXPECT_EQ(r->kept_first_skipped(), 1);
  EXPECT_EQ(r->rejected(), 1);
  ASSERT_EQ(r->errors_size(), 1);
  EXPECT_EQ(r->errors(0).batch_index(), 3);
  EXPECT_EQ(r->errors(0).sample_index(), 1);
  EXPECT_EQ(r->errors(0).field(), "value");
}

int PointsOf(const Connection& c, const std::string& tag) {
  fmpc::v1::QueryRequest q;
  q.add_tags(tag);
  fmpc::v1::QueryResponse qr;
  const grpc::Status status =
      CallUnary(c, c.historian(), &fmpc::v1::Historian::Stub::Query, q, &qr);
  if (status.error_code() == grpc::StatusCode::NOT_FOUND) return 0;
  EXPECT_TRUE(status.ok()) << status.error_message();
  return qr.series_size() == 1 ? qr.series(0).points_size() : -1;
}

// [10 valid samples, a message that does not parse, 10 valid samples]: the stream fails with
// INVALID_ARGUMENT naming batches[1]; the first batch is committed, nothing after it is. Once
// the server answered OK for the first batch alone and dropped the rest in silence.
TEST(Ingest, CorruptMessageFailsTheStream) {
  ::fmpc::testing::TempDir dir;
  TestServer server(TestConfig(dir.path(), false));
  auto c = server.Connect("");
  // A batch whose one sample has the tag "zz", to be spoiled into invalid UTF-8 below.
  std::string utf8 = Batch("zz", 0, 1, 0.0).SerializeAsString();
  utf8.replace(utf8.find("zz"), 2, "\xc3\x28");
  const std::string whole = Batch("TI-9", 0, 10, 0.0).SerializeAsString();
  const std::vector<std::pair<std::string, std::string>> corrupt = {
      {"stray 0xff byte", "\xff"},
      {"truncated field", whole.substr(0, whole.size() - 3)},
      {"invalid UTF-8 tag", utf8},
  };
  for (std::size_t k = 0; k < corrupt.size(); ++k) {
    SCOPED_TRACE(corrupt[k].first);
    const std::string tag = "C-" + std::to_string(k);
    fmpc::v1::IngestResponse response;
    const grpc::Status status =
        ::fmpc::testing::RawIngest(*c,
                                   {Batch(tag, 0, 10, 0.0).SerializeAsString(), corrupt[k].second,
                                    Batch(tag, 1000000, 10, 0.0).SerializeAsString()},
                                   &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_THAT(status.error_message(),
                HasSubstr("batches[1]: cannot parse as fmpc.v1.IngestBatch"));
    EXPECT_EQ(PointsOf(*c, tag), 10)
        << "the batch before the corrupt one is committed, no later one";
  }
  // The same three messages without the corrupt one are an ordinary stream.
  fmpc::v1::IngestResponse response;
  const grpc::Status ok =
      ::fmpc::testing::RawIngest(*c,
                                 {Batch("C-ok", 0, 10, 0.0).SerializeAsString(),
                                  Batch("C-ok", 1000000, 10, 0.0).SerializeAsString()},
                                 &response);
  ASSERT_TRUE(ok.ok()) << ok.error_message();
  EXPECT_EQ(response.batches(), 2);
  EXPECT_EQ(response.accepted(), 20);
  EXPECT_EQ(PointsOf(*c, "C-ok"), 20);
}

// Timestamps are µs UTC in [0, 9999-12-31T23:59:59.999999Z]: outside, a sample is rejected by
// index and field as every invalid sample is (INT64_MAX was once stored and could never be read
// back); the last valid microsecond is stored and read back.
TEST(Ingest, TimestampRangeEnforced) {
  ::fmpc::testing::TempDir dir;
  TestServer server(TestConfig(dir.path(), false));
  auto c = server.Connect("");
  constexpr int64_t kLast = 253402300799999999;  // 9999-12-31T23:59:59.999999Z
  fmpc::v1::IngestBatch batch;
  for (int64_t t : {std::numeric_limits<int64_t>::max(), kLast + 1, int64_t{-1},
                    std::numeric_limits<int64_t>::min(), kLast, int64_t{0}}) {
    fmpc::v1::Sample* s = batch.add_samples();
    s->set_tag("T-range");
    s->set_timestamp_us(t);
    s->set_value(1.0);
  }
  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(*c, {Batch("T-other", 0, 1, 0.0), batch});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->accepted(), 3);
  EXPECT_EQ(r->rejected(), 4);
  ASSERT_EQ(r->errors_size(), 4);
  for (int j = 0; j < 4; ++j) {
    EXPECT_EQ(r->errors(j).batch_index(), 1);
    EXPECT_EQ(r->errors(j).sample_index(), j);
    EXPECT_EQ(r->errors(j).field(), "timestamp_us");
    EXPECT_THAT(r->errors(j).message(), HasSubstr("[0, 253402300799999999]"));
  }
  fmpc::v1::QueryRequest q;
  q.add_tags("T-range");
  q.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
  fmpc::v1::QueryResponse qr;
  ASSERT_TRUE(CallUnary(*c, c->historian(), &fmpc::v1::Historian::Stub::Query, q, &qr).ok());
  ASSERT_EQ(qr.series_size(), 1);
  ASSERT_EQ(qr.series(0).points_size(), 2);
  EXPECT_EQ(qr.series(0).points(0).timestamp_us(), kLast);
  EXPECT_EQ(qr.series(0).points(1).timestamp_us(), 0);
}

}  // namespace
}  // namespace fmpc
