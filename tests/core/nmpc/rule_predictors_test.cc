// The NMPC objective's gradient on the rule predictors of core/rules and core/fractal (the
// predictors differentiate themselves with jets; the NMPC chains their Jacobian through the
// Δu → u map). Checked against central differences where the function is smooth: a stencil
// that straddles a membership corner shows up as two step sizes disagreeing, and is skipped.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <span>
#include <vector>

#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "core/fractal/incremental_rules.h"
#include "core/nmpc/problem.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "testing/cstr_test_plant.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

using testing::CstrTestPlant;

testing::CstrRun IdentificationRun(int samples, uint64_t seed) {
  testing::AprbsOptions a;
  a.seed = seed;
  return testing::SimulateCstr(testing::Aprbs(samples, a), 1.0);
}

ModelSpec CstrSpec(TNorm t_norm) {
  ModelSpec s = testing::SpecOf({{"R", CstrTestPlant::kOutputRange}},
                                {{"Ti", CstrTestPlant::kInputRange}}, 15'000'000, 3, 3);
  s.rules.alpha = 0.005;
  s.rules.t_norm = t_norm;
  return s;
}

std::unique_ptr<Predictor> RawPredictor(TNorm t_norm) {
  const testing::CstrRun run = IdentificationRun(3000, 1);
  AlignedSegment seg;
  seg.ts_us = 15'000'000;
  seg.values.resize(run.y.rows(), 2);
  seg.values.col(0) = run.y.col(0);
  seg.values.col(1) = run.u.col(0);
  const std::vector<AlignedSegment> segs = {seg};
  auto set = RawRuleSet::Build(CstrSpec(t_norm), segs);
  EXPECT_TRUE(set.ok()) << set.status();
  if (!set.ok()) return nullptr;
  return std::make_unique<RawRulePredictor>(*std::move(set));
}

std::unique_ptr<Predictor> FractalPredictor(const ChiOptions& chi) {
  const testing::CstrRun run = testing::ScaleCstrRun(IdentificationRun(2000, 1));
  auto rules = ExtractIncrementalRules({ScaledSegment{run.y, run.u}}, IncrementalLayout{});
  EXPECT_TRUE(rules.ok()) << rules.status();
  if (!rules.ok()) return nullptr;
  auto set = ReduceRules(*rules, FractalOptions{});
  EXPECT_TRUE(set.ok()) << set.status();
  if (!set.ok()) return nullptr;
  auto p = FractalRulePredictor::Create(*std::move(set), {CstrTestPlant::kOutputRange},
                                        {CstrTestPlant::kInputRange}, chi);
  EXPECT_TRUE(p.ok()) << p.status();
  if (!p.ok()) return nullptr;
  return std::move(*p);
}

// Objective gradient vs central differences at windows of a fresh run, Nc < N0 with the plan
// the run actually applied (inside the rules' coverage).
void CheckObjectiveGradient(const Predictor& predictor) {
  const testing::CstrRun run = IdentificationRun(600, 99);
  const int n = predictor.output_order(), m = predictor.input_order();
  NmpcOptions options;
  options.horizon = 10;
  options.control_horizon = 4;
  options.output_weight = Eigen::VectorXd::Constant(1, 1e4);  // (mol/L)⁻²: errors ~1e-2
  options.move_weight = Eigen::VectorXd::Constant(1, 1e-3);   // K⁻²
  int checked = 0, smooth = 0;
  for (int k = 30; k + 12 < run.y.rows(); k += 29) {
    NmpcRequest request;
    request.history.y = run.y.middleRows(k - n, n + 1).transpose();
    request.history.u = run.u.middleRows(k - m, m).transpose();
    request.setpoint = Eigen::MatrixXd::Constant(1, 1, run.y(k, 0) + 0.01);
    auto problem = MoveProblem::Create(predictor, options, request, Eigen::VectorXd());
    ASSERT_TRUE(problem.ok()) << problem.status();
    const Eigen::VectorXd x = problem->MovesFromPlan(run.u.middleRows(k, 10).transpose());
    MoveProblem::Evaluation ev;
    ASSERT_TRUE(problem->Evaluate(x, true, &ev).ok());
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      double fd[2];
      for (int t = 0; t < 2; ++t) {
        const double h = t == 0 ? 1e-4 : 5e-5;  // K
        Eigen::VectorXd up = x, dn = x;
        up[i] += h;
        dn[i] -= h;
        MoveProblem::Evaluation eu, ed;
        ASSERT_TRUE(problem->Evaluate(up, false, &eu).ok());
        ASSERT_TRUE(problem->Evaluate(dn, false, &ed).ok());
        fd[t] = (eu.objective - ed.objective) / (2.0 * h);
      }
      // One-sided slopes: a corner inside both central stencils makes them agree with each
      // other (both average the two sides) but not with the forward and backward slopes.
      double side[2];
      for (int t = 0; t < 2; ++t) {
        const double h = 1e-5;
        Eigen::VectorXd moved = x;
        moved[i] += t == 0 ? h : -h;
        MoveProblem::Evaluation e;
        ASSERT_TRUE(problem->Evaluate(moved, false, &e).ok());
        side[t] = (t == 0 ? e.objective - ev.objective : ev.objective - e.objective) / h;
      }
      const double scale = std::max(std::abs(fd[1]), 1e-6);
      ++checked;
      if (std::abs(fd[0] - fd[1]) > 1e-6 * scale) continue;      // a corner inside the stencil
      if (std::abs(side[0] - side[1]) > 1e-3 * scale) continue;  // a corner at x itself
      ++smooth;
      EXPECT_LE(std::abs(ev.gradient[i] - fd[1]), 1e-5 * scale)
          << "k " << k << " move " << i << " analytic " << ev.gradient[i] << " fd " << fd[1];
    }
  }
  EXPECT_GT(smooth, checked / 3) << smooth << " of " << checked;  // not vacuous
}

TEST(Nmpc, GradientMatchesFiniteDifferenceRaw) {
  for (TNorm t : {TNorm::kProduct, TNorm::kSoftMin, TNorm::kMin}) {
    SCOPED_TRACE(static_cast<int>(t));
    const std::unique_ptr<Predictor> p = RawPredictor(t);
    ASSERT_NE(p, nullptr);
    CheckObjectiveGradient(*p);
  }
}

TEST(Nmpc, GradientMatchesFiniteDifferenceFractal) {
  ChiOptions average;
  ChiOptions local_linear;
  local_linear.variant = ChiVariant::kLocalLinear;
  local_linear.context_width = 0.15;
  for (const ChiOptions& chi : {average, local_linear}) {
    SCOPED_TRACE(static_cast<int>(chi.variant));
    const std::unique_ptr<Predictor> p = FractalPredictor(chi);
    ASSERT_NE(p, nullptr);
    CheckObjectiveGradient(*p);
  }
}

}  // namespace
}  // namespace fmpc
