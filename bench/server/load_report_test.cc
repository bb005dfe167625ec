#include "bench/server/load_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "bench/server/load_generator.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

LoadOptions ValidIngest() {
  LoadOptions o;
  o.client.server = "127.0.0.1:50051";
  o.rpc = BenchRpc::kIngest;
  o.clients = 4;
  o.seconds = 1.0;
  return o;
}

TEST(LoadOptions, DefaultsWithServerAreValid) { EXPECT_TRUE(ValidIngest().Validate().ok()); }

TEST(LoadOptions, ErrorsNameTheFlag) {
  LoadOptions o = ValidIngest();
  o.clients = 0;
  EXPECT_THAT(std::string(o.Validate().message()),
              HasSubstr("--clients: must be in [1, 256], got 0"));
  o = ValidIngest();
  o.seconds = 0.0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--seconds"));
  o = ValidIngest();
  o.batch = 100001;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--batch"));
  o = ValidIngest();
  o.warmup_seconds = -1.0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--warmup"));
  o = ValidIngest();
  o.client.server.clear();
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--server"));
}

TEST(LoadOptions, PredictAndOptimizeRequireModel) {
  for (const BenchRpc rpc : {BenchRpc::kPredict, BenchRpc::kOptimize}) {
    LoadOptions o = ValidIngest();
    o.rpc = rpc;
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(s.message()), HasSubstr("--model: required"));
    o.model = "cstr";
    EXPECT_TRUE(o.Validate().ok());
  }
}

TEST(LoadOptions, MixRequiresModelAndSaneWeights) {
  LoadOptions o = ValidIngest();
  o.rpc = BenchRpc::kMix;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--model: required for --rpc mix"));
  o.model = "cstr";
  EXPECT_TRUE(o.Validate().ok());
  o.mix_weights[1] = 101;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--mix: each weight"));
  o.mix_weights[0] = o.mix_weights[1] = o.mix_weights[2] = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--mix: at least one"));
  EXPECT_EQ(BenchRpcName(*ParseBenchRpc("mix")), "mix");
}

TEST(LoadReport, MixJsonHasPerRpcFiguresAndLateCalls) {
  LoadResult r;
  r.rpc = BenchRpc::kMix;
  r.clients = 3;
  r.elapsed_seconds = 1.0;
  r.latency.Record(100);
  r.ok_calls = 2;
  r.by_rpc["ingest"].ok_calls = 1;
  r.by_rpc["ingest"].latency.Record(100);
  r.by_rpc["optimize"].errors = 4;
  r.late_calls = 0;
  const std::string json = FormatJsonReport(r, 0.5);
  EXPECT_THAT(json, StartsWith("{\"rpc\":\"mix\",\"clients\":3,"));
  EXPECT_THAT(json, HasSubstr("\"late_calls\":0"));
  EXPECT_THAT(json, HasSubstr("\"by_rpc\":{\"ingest\":{\"calls\":1,\"errors\":0,"));
  EXPECT_THAT(json, HasSubstr("\"optimize\":{\"calls\":0,\"errors\":4,"));
  EXPECT_THAT(FormatTextReport(r, 0.5), HasSubstr("optimize"));
}

TEST(LoadOptions, WindowFromRequestOnlyForModelCalls) {
  LoadOptions o = ValidIngest();
  o.window_from_request = true;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("--window-from-request"));
}

TEST(BenchRpc, ParsesNamesAndRejectsOthers) {
  for (const char* name : {"health", "predict", "optimize", "ingest"}) {
    absl::StatusOr<BenchRpc> rpc = ParseBenchRpc(name);
    ASSERT_TRUE(rpc.ok()) << name;
    EXPECT_EQ(BenchRpcName(*rpc), name);
  }
  EXPECT_THAT(std::string(ParseBenchRpc("query").status().message()), HasSubstr("--rpc"));
  EXPECT_FALSE(ParseChannelMode("pooled").ok());
  EXPECT_EQ(*ParseChannelMode("shared"), ChannelMode::kShared);
}

TEST(LoadResult, RatesOverTheMeasuredWindow) {
  LoadResult r;
  EXPECT_EQ(r.CallsPerSecond(), 0.0);  // nothing ran: no division by zero
  r.ok_calls = 50;
  r.samples = 500000;
  r.elapsed_seconds = 2.0;
  EXPECT_DOUBLE_EQ(r.CallsPerSecond(), 25.0);
  EXPECT_DOUBLE_EQ(r.SamplesPerSecond(), 250000.0);
}

TEST(LoadReport, JsonStartsWithTheContractKeysInOrder) {
  LoadResult r;
  r.rpc = BenchRpc::kHealth;
  r.clients = 2;
  for (int v = 1; v <= 100; ++v) r.latency.Record(v);
  r.ok_calls = 100;
  r.elapsed_seconds = 0.5;
  const std::string json = FormatJsonReport(r, 1.5);
  EXPECT_THAT(json, StartsWith("{\"rpc\":\"health\",\"clients\":2,\"p50_us\":50,\"p90_us\":90,"
                               "\"p99_us\":99,\"rps\":200.0,\"errors\":0,"));
  EXPECT_EQ(json.find('\n'), std::string::npos);
  EXPECT_EQ(json.find("samples_per_s"), std::string::npos);  // ingest only
  EXPECT_THAT(json, HasSubstr("\"load_avg_1m\":1.5"));
  EXPECT_EQ(json.back(), '}');
}

TEST(LoadReport, IngestJsonCarriesSamplesAndErrorCodes) {
  LoadResult r;
  r.rpc = BenchRpc::kIngest;
  r.clients = 1;
  r.samples = 1000;
  r.elapsed_seconds = 1.0;
  r.errors = 3;
  r.errors_by_code = {{"RESOURCE_EXHAUSTED", 2}, {"UNAVAILABLE", 1}};
  r.first_error = "UNAVAILABLE: \"down\"\n";
  const std::string json = FormatJsonReport(r, -1.0);
  EXPECT_THAT(json, HasSubstr("\"errors\":3,\"samples_per_s\":1000,"));
  EXPECT_THAT(json, HasSubstr("\"errors_by_code\":{\"RESOURCE_EXHAUSTED\":2,\"UNAVAILABLE\":1}"));
  EXPECT_THAT(json, HasSubstr("\"first_error\":\"UNAVAILABLE: \\\"down\\\"\\n\""));
}

TEST(LoadReport, ErrorTextIsEscaped) {
  LoadResult r;
  r.rpc = BenchRpc::kHealth;
  r.first_error = std::string(
      "a\x01"
      "b\\c",
      5);
  const std::string json = FormatJsonReport(r, 0.0);
  EXPECT_THAT(json, HasSubstr("\"first_error\":\"a\\u0001b\\\\c\""));
}

}  // namespace
}  // namespace fmpc
