// Bad input to the DCS side: `fmpc-plant identify/run` refuse unknown plants and scenarios,
// unreachable servers and missing models with a clear message and exit code 1, and the library
// refuses wrong roles, unknown models and models whose tags the plant does not have.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "absl/strings/str_cat.h"
#include "plants/dcs/dcs_session.h"
#include "plants/dcs/historian_stream.h"
#include "tests/e2e/run_command.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;
using testing::kAdminToken;
using testing::kHistorianToken;
using testing::kOperatorToken;

testing::CommandResult Plant(const std::string& args) {
  return testing::RunCommand(absl::StrCat(FMPC_PLANT_BINARY, " ", args));
}

// Port 1 on loopback: nothing listens there, the connection is refused at once.
constexpr char kNowhere[] = "--server 127.0.0.1:1";

TEST(DcsCli, UnknownPlantIsRefusedBeforeAnyCall) {
  for (const std::string& args :
       {absl::StrCat("run --plant boiler --scenario fig7 --controller pid ", kNowhere),
        absl::StrCat("identify --plant boiler ", kNowhere)}) {
    const testing::CommandResult r = Plant(args);
    EXPECT_EQ(r.exit_code, 1) << args << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr("boiler")) << args;
    EXPECT_THAT(r.output, ::testing::Not(HasSubstr("unreachable"))) << args;
  }
}

TEST(DcsCli, UnreachableServerIsAClearError) {
  testing::CommandResult r = Plant(absl::StrCat("identify --plant cstr --samples 50 ", kNowhere));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("127.0.0.1:1: unreachable"));
  r = Plant(
      absl::StrCat("run --plant cstr --scenario fig7 --controller nmpc --model cstr ", kNowhere));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("unreachable"));
}

TEST(DcsCli, BadScenarioControllerAndMissingModel) {
  testing::CommandResult r =
      Plant(absl::StrCat("run --plant cstr --scenario fig11 --controller pid ", kNowhere));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("fig11 is for plant column"));
  r = Plant(absl::StrCat("run --plant cstr --scenario nope --controller pid ", kNowhere));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("nope"));
  // A CLI11 usage error (missing required --plant) exits non-zero too.
  r = Plant("run --scenario fig7");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--plant"));
}

class DcsAgainstServer : public ::testing::Test {
 protected:
  DcsAgainstServer() : server_(testing::TestConfig(dir_.path(), /*with_tokens=*/true)) {}
  testing::TempDir dir_;
  testing::TestServer server_;
};

TEST_F(DcsAgainstServer, RunRefusesBadOptionsAndUnknownModel) {
  std::unique_ptr<Connection> historian = server_.Connect(kHistorianToken);
  std::unique_ptr<Connection> op = server_.Connect(kOperatorToken);
  ASSERT_TRUE(CheckReachable(*op).ok());
  DcsRunOptions o;
  o.plant = "cstr";
  o.scenario = "fig7";
  o.controller = "mpc";
  EXPECT_THAT(std::string(RunThroughServer(*historian, *op, o).status().message()),
              HasSubstr("--controller"));
  o.controller = "nmpc";
  EXPECT_THAT(std::string(RunThroughServer(*historian, *op, o).status().message()),
              HasSubstr("--model: required"));
  o.model = "no_such_model";
  absl::StatusOr<DcsRunSummary> r = RunThroughServer(*historian, *op, o);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound) << r.status();
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("no_such_model"));
  o.scenario = "ident_cstr";
  EXPECT_THAT(std::string(RunThroughServer(*historian, *op, o).status().message()),
              HasSubstr("identification run"));
  o.scenario = "fig7";
  o.start_us = 15'000'001;  // off the 15 s grid
  EXPECT_EQ(RunThroughServer(*historian, *op, o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(DcsAgainstServer, IdentifyRefusesBadOverridesAndWrongRole) {
  std::unique_ptr<Connection> historian = server_.Connect(kHistorianToken);
  std::unique_ptr<Connection> op = server_.Connect(kOperatorToken);
  IdentifyOptions id;
  id.plant = "cstr";
  id.samples = 50;
  id.center = {420.0, 430.0};  // the CSTR has one manipulated input
  absl::Status s = IdentifyToHistorian(*historian, id).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("--center"));
  id.center = {420.0};
  id.scenario = "fig7";
  EXPECT_THAT(std::string(IdentifyToHistorian(*historian, id).status().message()),
              HasSubstr("not an identification run"));
  id.scenario.clear();
  // The operator role may not ingest.
  s = IdentifyToHistorian(*op, id).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kPermissionDenied) << s;
  // The historian role can; a short run lands whole, ending at the requested stamp.
  id.end_us = int64_t{1'800'000'000} * 1'000'000 + 7;  // floored to the 15 s grid
  absl::StatusOr<IdentifySummary> ok = IdentifyToHistorian(*historian, id);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(ok->to_us, int64_t{1'800'000'000} * 1'000'000);
  EXPECT_EQ(ok->samples_sent, 2 * 2 * 51);  // two segments (A_i 1.0, 1.05) of 51 rows, 2 tags
  absl::StatusOr<int64_t> newest = NewestTimestampUs(*historian, {"R", "T_i"});
  ASSERT_TRUE(newest.ok()) << newest.status();
  EXPECT_EQ(*newest, ok->to_us);
}

TEST_F(DcsAgainstServer, ModelWithoutRuleSetOrWithOtherTagsIsRefused) {
  std::unique_ptr<Connection> admin = server_.Connect(kAdminToken);
  ASSERT_TRUE(testing::IngestBatches(*admin, testing::FirstOrderPlantData(400)).ok());
  fmpc::v1::CreateModelRequest create;
  fmpc::v1::ModelSpec& spec = *create.mutable_spec();
  spec.set_name("first_order");
  spec.set_sample_period_s(1.0);
  spec.set_output_order(2);
  spec.set_input_order(2);
  fmpc::v1::TagSpec* y = spec.add_outputs();
  y->set_tag("y");
  y->set_range_lo(0.0);
  y->set_range_hi(10.0);
  fmpc::v1::TagSpec* u = spec.add_inputs();
  u->set_tag("u");
  u->set_range_lo(0.0);
  u->set_range_hi(1.0);
  {
    auto context = admin->NewContext();
    fmpc::v1::Model model;
    ASSERT_TRUE(admin->models().CreateModel(context.get(), create, &model).ok());
  }
  DcsRunOptions o;
  o.plant = "cstr";
  o.scenario = "fig7";
  o.model = "first_order";
  // No rule set yet: refused before the run starts.
  absl::Status s = RunThroughServer(*admin, *admin, o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("rules rebuild"));
  {
    auto context = admin->NewContext();
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model("first_order");
    // A linear plant: the ARX baseline fits it exactly and the gate would refuse the rules.
    request.set_force_activation(true);
    auto reader = admin->models().RebuildRuleSet(context.get(), request);
    fmpc::v1::RebuildEvent event;
    bool done = false;
    while (reader->Read(&event)) done = done || event.has_done();
    ASSERT_TRUE(reader->Finish().ok());
    ASSERT_TRUE(done);
  }
  // With a rule set: its tags y, u are not the CSTR's R, T_i.
  s = RunThroughServer(*admin, *admin, o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("output tag 'y' is not an output of plant cstr"));
}

}  // namespace
}  // namespace fmpc
