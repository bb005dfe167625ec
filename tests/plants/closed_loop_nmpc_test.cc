// Closed loop on the SISO CSTR, Fig. 7 scenario (A_i 1 → 1.05 at t = 0, set point R = 0.505,
// Ts = 15 s, noise-free, seed 7): the best-tuned PID against NMPC on the true model, on the wrong
// A_i plus bias, on raw rules R1 and on fractal rules S. The rule sets are built only from
// identification data of the plant (an APRBS run at A_i = 1.00 through the plants'
// identification scenario): those controllers never see the plant's equations.
//
// ClosedLoop.Fig7TableOfEveryController prints the table of docs/CONTROL.md:
//   build-f/tests/plants/fmpc_plants_nmpc_test --gtest_filter=ClosedLoop.Fig7Table*
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "core/fractal/incremental_rules.h"
#include "core/rules/model_spec.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "gtest/gtest.h"
#include "plants/closed_loop.h"
#include "plants/cstr.h"
#include "plants/nmpc_controller.h"
#include "plants/physical_model_predictor.h"
#include "plants/pid_controller.h"
#include "plants/scenario.h"
#include "testing/cstr_fractal_tuning.h"
#include "testing/model_specs.h"
#include "tests/plants/named_scenario.h"

namespace fmpc {
namespace {

using ::fmpc::testing::NamedScenario;

struct Row {
  std::string controller;
  std::string tuning;
  OutputMetrics y;
  InputMetrics u;
  int fallbacks = 0;  // NMPC moves not from the full solve
};

Row ToRow(const ClosedLoopResult& r, int fallbacks = 0) {
  return Row{r.controller, r.tuning, r.outputs.at(0), r.inputs.at(0), fallbacks};
}

// The best-tuned PID baseline: SIMC refined by minimizing the scenario's IAE, PI and PID, the
// better of the two.
Row BestPid(const Scenario& fig7) {
  Row best;
  best.y.iae = 1e300;
  for (PidType type : {PidType::kPi, PidType::kPid}) {
    PidDesignOptions o;
    o.type = type;
    o.tune_by_iae = true;
    absl::StatusOr<PidDesign> design = DesignPid(fig7, o);
    EXPECT_TRUE(design.ok()) << design.status();
    if (!design.ok()) continue;
    MultiLoopPid pid(type == PidType::kPi ? "pi" : "pid", design->loops);
    absl::StatusOr<ClosedLoopResult> r = RunClosedLoop(fig7, pid);
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok()) continue;
    Row row = ToRow(*r);
    row.tuning = design->method + ": " + row.tuning;
    if (row.y.iae < best.y.iae) best = row;
  }
  return best;
}

NmpcOptions BaseNmpc(int nc, double move_weight, DisturbanceModel disturbance) {
  NmpcOptions o;
  o.horizon = 10;
  o.control_horizon = nc;
  o.move_weight = Eigen::VectorXd::Constant(1, move_weight);
  o.disturbance = disturbance;
  o.time_budget_s = 2.0;
  return o;
}

absl::StatusOr<Row> RunNmpc(const Scenario& fig7, Predictor* predictor, const std::string& name,
                            const std::string& description, NmpcOptions options,
                            std::function<void()> on_reset = nullptr, bool screen = false,
                            NmpcControllerStats* stats = nullptr) {
  NmpcControllerOptions co;
  co.screen_ramps = screen;
  co.name = name;
  co.predictor_description = description;
  co.nmpc = std::move(options);
  co.on_reset = std::move(on_reset);
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<NmpcController> c,
                        NmpcController::Create(predictor, std::move(co)));
  FMPC_ASSIGN_OR_RETURN(ClosedLoopResult r, RunClosedLoop(fig7, *c));
  if (stats != nullptr) *stats = c->stats();
  return ToRow(r, c->stats().moves - c->stats().rung_count[0]);
}

absl::StatusOr<Row> PhysicalNmpc(const Scenario& fig7, double model_a_i, const std::string& name,
                                 bool identify = false) {
  PhysicalModelPredictorOptions po;
  // Eq. 5: A_i re-estimated by least squares over the last N1 = 4 samples.
  if (identify) po.identify = OnlineIdentificationOptions{0, 4, 0.8, 1.2, 5};
  po.sample_period = fig7.sample_period;
  po.disturbance = Eigen::VectorXd::Constant(1, model_a_i);
  // The run starts at the A_i = 1.00 steady state (the step acts from t = 0 on).
  po.initial_disturbance = Eigen::VectorXd::Constant(1, 1.0);
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PhysicalModelPredictor> p,
                        PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), po));
  PhysicalModelPredictor* raw = p.get();
  return RunNmpc(fig7, raw, name, raw->Describe(), BaseNmpc(3, 1e-7, DisturbanceModel::kBias),
                 [raw] { raw->ResetState(); });
}

// Identification data, scaled by the plant's engineering ranges: one APRBS run at A_i = 1.00
// from the plants' identification scenario, centred lower than ident_cstr's 427 K so that it
// also covers the ≈ 413 K the disturbance drives T_i to.
struct IdentificationData {
  ScaledSegment segment;
  CstrModel model;
};

IdentificationData Identify(double center = 420.0, double amplitude = 15.0, int samples = 4000) {
  Scenario s = NamedScenario("ident_cstr");
  s.initial_input = Eigen::VectorXd::Constant(1, center);
  s.excitation->amplitude = Eigen::VectorXd::Constant(1, amplitude);
  s.excitation->disturbance_values = {1.0};
  s.excitation->segment_duration = samples * s.sample_period;
  absl::StatusOr<std::vector<Trajectory>> runs = RunIdentification(s);
  EXPECT_TRUE(runs.ok()) << runs.status();
  IdentificationData id;
  const Tag& ry = id.model.outputs()[0];
  const Tag& ru = id.model.inputs()[0];
  const Trajectory& tr = runs->at(0);
  id.segment.y = ((tr.y_measured.row(0).transpose().array() - ry.lo) / ry.span()).matrix();
  id.segment.u = ((tr.u.row(0).transpose().array() - ru.lo) / ru.span()).matrix();
  return id;
}

ModelSpec CstrSpec(const CstrModel& model, double ts) {
  const Tag& y = model.outputs()[0];
  const Tag& u = model.inputs()[0];
  return testing::SpecOf({{y.name, {y.lo, y.hi}}}, {{u.name, {u.lo, u.hi}}},
                         static_cast<int64_t>(ts * 1e6), 3, 3);
}

absl::StatusOr<Row> RawRuleNmpc(const Scenario& fig7, const IdentificationData& id) {
  Eigen::MatrixXd seg(id.segment.y.rows(), 2);
  seg << id.segment.y, id.segment.u;
  FMPC_ASSIGN_OR_RETURN(RawRuleSet r1,
                        RawRuleSet::BuildFromScaled(CstrSpec(id.model, fig7.sample_period),
                                                    std::span<const Eigen::MatrixXd>(&seg, 1)));
  const std::string description =
      absl::StrCat("raw R1 (", r1.size(), " rules, n = m = 3, fuzzy eq. 8-9, min t-norm)");
  RawRulePredictor predictor(std::move(r1));
  return RunNmpc(fig7, &predictor, "nmpc-raw-r1", description,
                 BaseNmpc(3, 1e-7, DisturbanceModel::kBias));
}

// The fractal predictor used for the pass/fail test (docs/CONTROL.md, "levers").
struct FractalTuning {
  FractalOptions reduce;
  ChiOptions chi;
  NmpcOptions nmpc;
  bool screen = false;
};

FractalTuning BestFractalTuning() {
  FractalTuning t;
  t.reduce = testing::CstrReduceOptions();
  t.chi = testing::CstrChiOptions();
  // N0 = 10, Nc = 3, almost no move suppression (the 5 K rate limit does the damping), no bias
  // (the incremental rules restart from the measured y_k), ramp screening against the local
  // minima of the piecewise-smooth χ.
  t.nmpc = BaseNmpc(3, 1e-9, DisturbanceModel::kNone);
  t.screen = true;
  return t;
}

absl::StatusOr<Row> FractalNmpc(const Scenario& fig7, const IdentificationData& id,
                                const FractalTuning& t, NmpcControllerStats* stats = nullptr) {
  IncrementalLayout layout;  // ny = nu = 1, n = m = 3
  FMPC_ASSIGN_OR_RETURN(IncrementalRules rules, ExtractIncrementalRules({id.segment}, layout));
  ReductionSummary summary;
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(rules, t.reduce, &summary));
  const int size = s.size();
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<FractalRulePredictor> p,
                        FractalRulePredictor::Create(
                            std::move(s), {{id.model.outputs()[0].lo, id.model.outputs()[0].hi}},
                            {{id.model.inputs()[0].lo, id.model.inputs()[0].hi}}, t.chi));
  const std::string description = absl::StrFormat(
      "fractal S (|R| = %d → |S| = %d, joint, eps %.2g), %s, context w %.2g λ %.2g, K %d",
      rules.size(), size, t.reduce.epsilon,
      t.chi.variant == ChiVariant::kLocalLinear ? "local_linear" : "average", t.chi.context_width,
      t.chi.context_filter, t.chi.neighbors);
  return RunNmpc(fig7, p.get(), "nmpc-fractal", description, t.nmpc, nullptr, t.screen, stats);
}

void PrintTable(const std::vector<Row>& rows) {
  std::printf("\nFig. 7, SISO CSTR (A_i 1 -> 1.05 at t = 0, R_s = 0.505, Ts = 15 s, 1500 s)\n");
  std::printf(
      "| controller | IAE (mol/L)s | ISE (mol/L)^2 s | max dev mol/L | settling s | "
      "T_i travel K | fallbacks | tuning |\n|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::printf("| %s | %.4f | %.3e | %.4f | %.0f | %.1f | %d | %s |\n", r.controller.c_str(),
                r.y.iae, r.y.ise, r.y.max_deviation, r.y.settling_time, r.u.travel, r.fallbacks,
                r.tuning.c_str());
  }
  std::fflush(stdout);
}

TEST(ClosedLoop, FractalNmpcBeatsPidOnCstr) {
  const Scenario fig7 = NamedScenario("fig7");
  const Row pid = BestPid(fig7);
  const IdentificationData id = Identify();
  absl::StatusOr<Row> fractal = FractalNmpc(fig7, id, BestFractalTuning());
  ASSERT_TRUE(fractal.ok()) << fractal.status();
  PrintTable({pid, *fractal});
  EXPECT_LT(fractal->y.iae, pid.y.iae);
  EXPECT_GE(fractal->y.settling_time, 0.0) << "fractal NMPC did not settle";
}

// The solver converges on the fractal χ{S} of Fig. 7, kinks and plateaus included: at least 95 %
// of the moves come from a full solve that ended CONVERGED (not stalled, capped or a fallback
// rung), with Ipopt (what the server uses for χ{S}) and with the SQP.
TEST(Nmpc, ConvergesOnFig7Windows) {
  const Scenario fig7 = NamedScenario("fig7");
  const IdentificationData id = Identify();
  for (MoveSolver solver : {MoveSolver::kIpopt, MoveSolver::kSqp}) {
    SCOPED_TRACE(solver == MoveSolver::kSqp ? "sqp" : "ipopt");
    FractalTuning t = BestFractalTuning();
    t.nmpc.solver = solver;
    t.nmpc.time_budget_s = 60.0;  // iteration caps and convergence end the solves, not the clock
    NmpcControllerStats stats;
    absl::StatusOr<Row> fractal = FractalNmpc(fig7, id, t, &stats);
    ASSERT_TRUE(fractal.ok()) << fractal.status();
    ASSERT_GT(stats.moves, 90);
    EXPECT_EQ(stats.rung_count[0], stats.moves);
    EXPECT_GE(stats.converged_full_solves, 0.95 * stats.moves)
        << stats.converged_full_solves << " of " << stats.moves;
  }
}

TEST(ClosedLoop, TrueModelNmpcBeatsPidOnCstr) {
  const Scenario fig7 = NamedScenario("fig7");
  const Row pid = BestPid(fig7);
  absl::StatusOr<Row> truth = PhysicalNmpc(fig7, 1.05, "nmpc-true-model");
  ASSERT_TRUE(truth.ok()) << truth.status();
  PrintTable({pid, *truth});
  EXPECT_LT(truth->y.iae, pid.y.iae);
  EXPECT_EQ(truth->fallbacks, 0);
  EXPECT_GE(truth->y.settling_time, 0.0);
}

TEST(ClosedLoop, Fig7TableOfEveryController) {
  const Scenario fig7 = NamedScenario("fig7");
  std::vector<Row> rows;
  rows.push_back(BestPid(fig7));
  absl::StatusOr<Row> r = PhysicalNmpc(fig7, 1.05, "nmpc-true-model");
  ASSERT_TRUE(r.ok()) << r.status();
  rows.push_back(*r);
  r = PhysicalNmpc(fig7, 1.00, "nmpc-wrong-Ai+bias");
  ASSERT_TRUE(r.ok()) << r.status();
  rows.push_back(*r);
  r = PhysicalNmpc(fig7, 1.00, "nmpc-wrong-Ai+eq5+bias", /*identify=*/true);
  ASSERT_TRUE(r.ok()) << r.status();
  rows.push_back(*r);
  const IdentificationData id = Identify();
  r = RawRuleNmpc(fig7, id);
  ASSERT_TRUE(r.ok()) << r.status();
  rows.push_back(*r);
  r = FractalNmpc(fig7, id, BestFractalTuning());
  ASSERT_TRUE(r.ok()) << r.status();
  rows.push_back(*r);
  PrintTable(rows);
  // Every controller ran the whole scenario and reports finite figures; the wrong model with
  // bias still removes the offset (eq. 7).
  for (const Row& row : rows) EXPECT_TRUE(std::isfinite(row.y.iae)) << row.controller;
  EXPECT_GE(rows[2].y.settling_time, 0.0) << "wrong-A_i NMPC with bias did not settle";
}

TEST(NmpcController, RejectsNullPredictorBadOptionsAndMissingConstraints) {
  NmpcControllerOptions co;
  EXPECT_EQ(NmpcController::Create(nullptr, co).status().code(),
            absl::StatusCode::kInvalidArgument);
  PhysicalModelPredictorOptions po;
  po.sample_period = 15.0;
  absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> p =
      PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), po);
  ASSERT_TRUE(p.ok());
  co.nmpc.horizon = 0;
  absl::Status s = NmpcController::Create(p->get(), co).status();
  EXPECT_NE(s.message().find("horizon"), std::string::npos) << s;
  co.nmpc.horizon = 10;
  co.nmpc.control_horizon = 3;
  absl::StatusOr<std::unique_ptr<NmpcController>> c = NmpcController::Create(p->get(), co);
  ASSERT_TRUE(c.ok()) << c.status();
  ControllerInput in;
  EXPECT_EQ((*c)->Move(in).status().code(), absl::StatusCode::kFailedPrecondition);
  // A SISO predictor with a two-loop pairing: the whole-plant channels are used instead.
  ControllerContext ctx;
  CstrModel model;
  ctx.model = &model;
  ctx.controlled_outputs = {0, 0};
  ctx.manipulated_inputs = {0, 0};
  EXPECT_EQ((*c)->Reset(ctx).code(), absl::StatusCode::kInvalidArgument);  // no constraints
  ctx.constraints = model.input_constraints();
  ctx.initial_input = model.nominal_input();
  EXPECT_EQ((*c)->Reset(ctx).code(), absl::StatusCode::kOk);  // falls back to the whole plant
  EXPECT_NE((*c)->tuning_description().find("N0=10, Nc=3"), std::string::npos);
  EXPECT_EQ((*c)->setpoint_preview(), 10);
  EXPECT_EQ((*c)->output_order(), 0);
  EXPECT_EQ((*c)->input_order(), 1);
}

}  // namespace
}  // namespace fmpc
