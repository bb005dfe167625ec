// The closed-loop runner, scenarios, APRBS and the PID baselines on the plants.
#include "plants/closed_loop.h"

#include <cmath>
#include <memory>
#include <set>

#include "gtest/gtest.h"
#include "plants/column.h"
#include "plants/cstr.h"
#include "plants/pid_controller.h"
#include "plants/plant_registry.h"
#include "plants/prbs.h"
#include "plants/scenario.h"
#include "tests/plants/named_scenario.h"

namespace fmpc {
namespace {

using ::fmpc::testing::NamedScenario;

TEST(Pid, ClosedLoopRejectsCstrDisturbance) {
  const Scenario s = NamedScenario("fig7");
  PidDesignOptions o;
  o.type = PidType::kPid;
  absl::StatusOr<PidDesign> design = DesignPid(s, o);
  ASSERT_TRUE(design.ok()) << design.status();
  ASSERT_EQ(design->loops.size(), 1u);
  EXPECT_GT(design->loops[0].tuning.kc, 0.0);  // dR/dT_i > 0 at T_i = 427 K
  EXPECT_GT(design->loops[0].tuning.tau_d, 0.0);
  MultiLoopPid pid("pid", design->loops);
  absl::StatusOr<ClosedLoopResult> r = RunClosedLoop(s, pid);
  ASSERT_TRUE(r.ok()) << r.status();
  const double band = 0.02 * (0.56 - 0.40);
  const OutputMetrics& m = r->outputs.at(0);
  EXPECT_GT(m.max_deviation, band);  // the disturbance really moved R (open loop: +0.025)
  EXPECT_GE(m.settling_time, 0.0) << "R did not settle";
  const Eigen::VectorXd& t = r->trajectory.t;
  for (int k = 0; k < t.size(); ++k) {
    if (t[k] >= m.settling_time) {
      EXPECT_LE(std::abs(r->trajectory.y_true(0, k) - 0.505), band) << "t = " << t[k];
    }
  }
  EXPECT_NEAR(r->trajectory.y_true(0, t.size() - 1), 0.505, 1e-3);
  EXPECT_LT(r->trajectory.u(0, t.size() - 1), 420.0);  // T_i moved down towards ≈ 413 K
  EXPECT_NE(r->tuning.find("Kc="), std::string::npos);
}

TEST(Pid, IaeTuningDoesNoWorseThanSimc) {
  const Scenario s = NamedScenario("fig7");
  PidDesignOptions o;
  o.type = PidType::kPi;
  o.tune_by_iae = true;
  o.tuner.max_evaluations = 40;
  absl::StatusOr<PidDesign> design = DesignPid(s, o);
  ASSERT_TRUE(design.ok()) << design.status();
  EXPECT_EQ(design->method, "simc+iae");
  EXPECT_LE(design->tuner.best_cost, design->tuner.initial_cost);
  EXPECT_NE(design->tuner.termination, TunerSummary::Termination::kFailed);
  EXPECT_LE(design->tuner.evaluations, 40 + 8);  // a shrink may finish past the budget
}

TEST(ClosedLoop, MetricsOfAKnownTrajectory) {
  Trajectory tr;
  const int n = 10;
  tr.t = Eigen::VectorXd::LinSpaced(n + 1, 0.0, n);
  tr.y_true = Eigen::MatrixXd::Zero(1, n + 1);
  tr.setpoint = Eigen::MatrixXd::Zero(1, n + 1);
  tr.u = Eigen::MatrixXd::Zero(1, n + 1);
  // Error 0.5 at samples 1–4, then 0.01 (inside a 2 % band of span 1).
  for (int k = 1; k <= n; ++k) tr.y_true(0, k) = k <= 4 ? 0.5 : 0.01;
  tr.u(0, 3) = 1.0;  // up 1 and back down: travel 2
  const OutputMetrics m = ComputeOutputMetrics(tr, 0, 1.0, 0.0);
  EXPECT_NEAR(m.iae, 4 * 0.5 + 6 * 0.01, 1e-12);
  EXPECT_NEAR(m.ise, 4 * 0.25 + 6 * 1e-4, 1e-12);
  EXPECT_NEAR(m.itae, 0.5 * (1 + 2 + 3 + 4) + 0.01 * (5 + 6 + 7 + 8 + 9 + 10), 1e-12);
  EXPECT_NEAR(m.max_deviation, 0.5, 1e-12);
  EXPECT_NEAR(m.settling_time, 5.0, 1e-12);
  EXPECT_NEAR(ComputeInputMetrics(tr, 0).travel, 2.0, 1e-12);
  tr.y_true(0, n) = 0.5;  // outside the band at the end: not settled
  EXPECT_EQ(ComputeOutputMetrics(tr, 0, 1.0, 0.0).settling_time, -1.0);
}

// A controller that asks for a fixed input and records what it was given.
class Scripted final : public Controller {
 public:
  explicit Scripted(Eigen::VectorXd u) : u_(std::move(u)) {}
  std::string name() const override { return "scripted"; }
  std::string tuning_description() const override { return "fixed"; }
  int output_order() const override { return 2; }
  int input_order() const override { return 3; }
  int setpoint_preview() const override { return 4; }
  absl::Status Reset(const ControllerContext& c) override {
    context_ = c;
    return absl::OkStatus();
  }
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& in) override {
    EXPECT_EQ(in.history.y.rows(), 1);
    EXPECT_EQ(in.history.y.cols(), 3);
    EXPECT_EQ(in.history.u.cols(), 3);
    EXPECT_EQ(in.history.y(0, 2), in.y[0]);  // newest measurement last
    EXPECT_EQ(in.history.u(0, 2), in.last_u[0]);
    EXPECT_EQ(in.setpoint_preview.cols(), 4);
    ++moves_;
    return u_;
  }
  Eigen::VectorXd u_;
  ControllerContext context_;
  int moves_ = 0;
};

TEST(ClosedLoop, ClampsToBoundsAndRateLimitsAndFollowsTheHistoryContract) {
  Scenario s = NamedScenario("fig7");
  s.duration = 300.0;
  Scripted c(Eigen::VectorXd::Constant(1, 1000.0));  // far above T_i ≤ 450 K
  absl::StatusOr<ClosedLoopResult> r = RunClosedLoop(s, c);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(c.moves_, 20);
  EXPECT_EQ(c.context_.sample_period, 15.0);
  const Eigen::MatrixXd& u = r->trajectory.u;
  for (int k = 0; k < u.cols(); ++k) {
    EXPECT_LE(u(0, k), 450.0);
    const double prev = k == 0 ? 427.0 : u(0, k - 1);
    EXPECT_LE(std::abs(u(0, k) - prev), 5.0 + 1e-9);
  }
  EXPECT_EQ(u(0, u.cols() - 1), 450.0);
  EXPECT_EQ(r->inputs[0].clamped_samples, 20);
}

TEST(ClosedLoop, RejectsControllersReturningWrongSizesOrNaN) {
  Scenario s = NamedScenario("fig7");
  s.duration = 60.0;
  Scripted wrong(Eigen::VectorXd::Zero(2));
  EXPECT_EQ(RunClosedLoop(s, wrong).status().code(), absl::StatusCode::kInvalidArgument);
  Scripted nan(Eigen::VectorXd::Constant(1, std::nan("")));
  EXPECT_EQ(RunClosedLoop(s, nan).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Scenario, EveryNamedScenarioIsValidForItsPlant) {
  for (const std::string& name : ScenarioNames()) {
    const Scenario s = NamedScenario(name.c_str());
    absl::StatusOr<std::unique_ptr<PlantModel>> m = MakePlantModel(s.plant);
    ASSERT_TRUE(m.ok()) << name;
    EXPECT_TRUE(s.Validate(**m).ok()) << name << ": " << s.Validate(**m);
  }
  for (const char* fig : {"fig7", "fig8", "fig9", "fig10", "fig11", "fig12", "fig13", "fig14"}) {
    EXPECT_TRUE(FindScenario(fig).ok()) << fig;
  }
}

TEST(Scenario, FiguresCarryThePapersSchedules) {
  EXPECT_EQ(NamedScenario("fig8").noise_percent, 8.0);
  EXPECT_EQ(NamedScenario("fig14").noise_percent, 2.0);
  EXPECT_EQ(NamedScenario("fig14").controlled_outputs.size(), 2u);
  EXPECT_EQ(NamedScenario("fig11").controlled_outputs.size(), 1u);
  const Scenario f13 = NamedScenario("fig13");
  const Eigen::VectorXd r0 = Eigen::Vector2d(0.998, 0.001);
  EXPECT_EQ(ValueAt(f13.setpoint_steps, r0, 149.0)[0], 0.998);
  EXPECT_EQ(ValueAt(f13.setpoint_steps, r0, 150.0)[0], 0.9975);
  EXPECT_EQ(ValueAt(f13.disturbance_steps, Eigen::VectorXd::Constant(1, 0.3), 0.0)[0], 0.2);
  EXPECT_EQ(LastEventTime(f13), 150.0);
  EXPECT_EQ(
      ValueAt(NamedScenario("fig12").disturbance_steps, Eigen::VectorXd::Constant(1, 0.3), 1.0)[0],
      0.25);
}

TEST(Scenario, UnknownNamesAndBadScenariosAreErrors) {
  EXPECT_EQ(FindScenario("fig99").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(MakePlantModel("boiler").status().code(), absl::StatusCode::kNotFound);
  CstrModel m;
  Scenario s = NamedScenario("fig7");
  s.setpoint_steps = {{10.0, 3, 0.5}};
  EXPECT_EQ(s.Validate(m).code(), absl::StatusCode::kInvalidArgument);
  s = NamedScenario("fig7");
  s.initial_input = Eigen::VectorXd::Zero(2);
  EXPECT_EQ(s.Validate(m).code(), absl::StatusCode::kInvalidArgument);
  s = NamedScenario("fig7");
  s.sample_period = std::nan("");
  EXPECT_EQ(s.Validate(m).code(), absl::StatusCode::kInvalidArgument);
  s = NamedScenario("fig9");
  EXPECT_EQ(s.Validate(m).code(), absl::StatusCode::kInvalidArgument);  // wrong plant
}

TEST(Prbs, RespectsBoundsAndRateLimitsAndIsSeeded) {
  PrbsOptions o;
  o.center = Eigen::Vector2d(427.0, 100.0);
  o.amplitude = Eigen::Vector2d(40.0, 5.0);  // beyond the upper bound on input 0
  o.constraints.u_min = Eigen::Vector2d(400.0, 90.0);
  o.constraints.u_max = Eigen::Vector2d(450.0, 110.0);
  o.constraints.du_max = Eigen::Vector2d(5.0, 0.5);
  o.seed = 3;
  absl::StatusOr<AmplitudeModulatedPrbs> a = AmplitudeModulatedPrbs::Create(o);
  absl::StatusOr<AmplitudeModulatedPrbs> b = AmplitudeModulatedPrbs::Create(o);
  ASSERT_TRUE(a.ok() && b.ok());
  const Eigen::MatrixXd u = a->Generate(3000);
  EXPECT_EQ(u, b->Generate(3000));
  EXPECT_EQ(u.col(0), o.center);
  std::set<long> levels;
  for (int k = 0; k < u.cols(); ++k) {
    for (int i = 0; i < 2; ++i) {
      EXPECT_GE(u(i, k), o.constraints.u_min[i]);
      EXPECT_LE(u(i, k), o.constraints.u_max[i]);
      if (k > 0) {
        EXPECT_LE(std::abs(u(i, k) - u(i, k - 1)), o.constraints.du_max[i] + 1e-12);
      }
    }
    levels.insert(std::lround(u(1, k) * 10));
  }
  EXPECT_GT(levels.size(), 20u);  // amplitude-modulated: many levels, not two
  EXPECT_GT(u.row(0).maxCoeff(), 445.0);
  EXPECT_LT(u.row(0).minCoeff(), 405.0);
  o.seed = 4;
  EXPECT_NE(AmplitudeModulatedPrbs::Create(o)->Generate(3000), u);
}

TEST(Prbs, RejectsBadOptions) {
  PrbsOptions o;
  o.center = Eigen::VectorXd::Constant(1, 0.0);
  o.amplitude = Eigen::VectorXd::Constant(1, 1.0);
  o.constraints.u_min = Eigen::VectorXd::Constant(1, -1.0);
  o.constraints.u_max = Eigen::VectorXd::Constant(1, 1.0);
  o.constraints.du_max = Eigen::VectorXd::Constant(1, 0.1);
  EXPECT_TRUE(o.Validate().ok());
  PrbsOptions bad = o;
  bad.amplitude[0] = 0.0;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = o;
  bad.max_hold = 1;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = o;
  bad.constraints.du_max = Eigen::VectorXd::Zero(2);
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = o;
  bad.center[0] = std::nan("");
  EXPECT_EQ(AmplitudeModulatedPrbs::Create(bad).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(Identification, CstrRunHasOneSegmentPerDisturbanceValue) {
  absl::StatusOr<std::vector<Trajectory>> segs = RunIdentification(NamedScenario("ident_cstr"));
  ASSERT_TRUE(segs.ok()) << segs.status();
  ASSERT_EQ(segs->size(), 2u);
  EXPECT_EQ((*segs)[0].d(0, 0), 1.0);
  EXPECT_EQ((*segs)[1].d(0, 0), 1.05);
  for (const Trajectory& tr : *segs) {
    EXPECT_EQ(tr.t.size(), 2001);
    EXPECT_LE(tr.u.maxCoeff(), 450.0);
    EXPECT_GE(tr.u.minCoeff(), 400.0);
    EXPECT_GT(tr.u.maxCoeff() - tr.u.minCoeff(), 15.0);  // really excited
  }
  EXPECT_EQ(RunIdentification(NamedScenario("fig7")).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ColumnScenario, TrimPutsTheColumnAtTheTable1ProductSpecs) {
  const Scenario s = NamedScenario("fig11");
  absl::StatusOr<std::unique_ptr<PlantModel>> m = MakePlantModel("column");
  ASSERT_TRUE(m.ok());
  absl::StatusOr<OperatingPoint> op = InitialOperatingPoint(s, **m);
  ASSERT_TRUE(op.ok()) << op.status();
  EXPECT_NEAR(op->y[0], 0.998, 1e-8);
  EXPECT_NEAR(op->y[1], 0.001, 1e-8);
  EXPECT_NEAR(op->setpoint[0], 0.998, 1e-8);
  // Within 5 % of Table 1's reflux and of the nominal boil-up.
  EXPECT_NEAR(op->u[0] / (*m)->nominal_input()[0], 1.0, 0.05) << op->u[0];
  EXPECT_NEAR(op->u[1] / (*m)->nominal_input()[1], 1.0, 0.05) << op->u[1];
  absl::StatusOr<ColumnProfile> p =
      static_cast<const ColumnModel&>(**m).Profile(op->x, op->u, op->d);
  ASSERT_TRUE(p.ok());
  EXPECT_NEAR(p->distillate, 13495.0, 2.0);  // Table 1, by the component balance
}

}  // namespace
}  // namespace fmpc
