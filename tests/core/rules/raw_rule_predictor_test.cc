#include "core/rules/raw_rule_predictor.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

// A nonlinear MIMO-capable plant in engineering units, sampled into one aligned segment:
//   y0+ = 0.7 y0 + 0.3 sin(u0) + 0.1 u1,   y1+ = 0.5 y1 + 0.2 y0 u0 (when ny = 2, nu = 2)
// SISO uses only y0 and u0. Values: y in about [0, 1], u in [0, 2].
AlignedSegment PlantData(int ny, int nu, int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 2.0);
  AlignedSegment seg;
  seg.ts_us = 1'000'000;
  seg.values.resize(rows, ny + nu);
  double y0 = 0.3, y1 = 0.2;
  double u0 = 1.0, u1 = 1.0;
  for (int k = 0; k < rows; ++k) {
    if (k % 3 == 0) {  // hold inputs for three samples so windows resemble a plan
      u0 = u(rng);
      u1 = u(rng);
    }
    seg.values(k, 0) = y0;
    if (ny == 2) seg.values(k, 1) = y1;
    seg.values(k, ny) = u0;
    if (nu == 2) seg.values(k, ny + 1) = u1;
    const double n0 = 0.7 * y0 + 0.3 * std::sin(u0) + (nu == 2 ? 0.1 * u1 : 0.0);
    const double n1 = 0.5 * y1 + 0.2 * y0 * u0;
    y0 = n0;
    y1 = n1;
  }
  return seg;
}

ModelSpec Spec(int ny, int nu, int n, int m) {
  ModelSpec s = testing::NumberedSpec(ny, nu, n, m, {-0.5, 1.5}, {0.0, 2.0});
  s.rules.alpha = 0.005;
  s.rules.beta = 0.12;
  return s;
}

RawRulePredictor MakePredictor(const ModelSpec& spec, int rows = 6000) {
  const std::vector<AlignedSegment> segs = {PlantData(spec.ny(), spec.nu(), rows, 3)};
  auto set = RawRuleSet::Build(spec, segs);
  EXPECT_TRUE(set.ok()) << set.status();
  return RawRulePredictor(*std::move(set));
}

// A predictor of `spec` and the plant run it was built from (MakePredictor's), whose windows
// (WindowAt) it should predict well.
struct Trained {
  Trained(const ModelSpec& spec, int rows)
      : run(PlantData(spec.ny(), spec.nu(), rows, 3)), predictor(MakePredictor(spec, rows)) {}
  AlignedSegment run;
  RawRulePredictor predictor;
};

// History and plan taken from a run at sample k.
struct Window {
  History history;
  Eigen::MatrixXd plan;
};
Window WindowAt(const AlignedSegment& seg, const ModelSpec& spec, int k, int steps) {
  const int ny = spec.ny(), nu = spec.nu(), n = spec.output_order, m = spec.input_order;
  Window w;
  w.history.y.resize(ny, n + 1);
  w.history.u.resize(nu, m);
  w.plan.resize(nu, steps);
  for (int c = 0; c <= n; ++c) {
    w.history.y.col(c) = seg.values.row(k - n + c).head(ny).transpose();
  }
  for (int c = 0; c < m; ++c) {
    w.history.u.col(c) = seg.values.row(k - m + c).segment(ny, nu).transpose();
  }
  for (int c = 0; c < steps; ++c) w.plan.col(c) = seg.values.row(k + c).segment(ny, nu).transpose();
  return w;
}

TEST(RawRulePredictor, ReportsItsShape) {
  const RawRulePredictor p = MakePredictor(Spec(1, 1, 2, 3), 200);
  EXPECT_EQ(p.ny(), 1);
  EXPECT_EQ(p.nu(), 1);
  EXPECT_EQ(p.output_order(), 2);
  EXPECT_EQ(p.input_order(), 3);
}

// The predictor's indexing (history oldest first, the plan supplying u_k) must give the same
// first step as eq. 8–9 on the hand-built antecedent [y_k … y_{k−n}, u_k … u_{k−m}].
TEST(RawRulePredictor, FirstStepMatchesTheHandBuiltAntecedent) {
  const ModelSpec spec = Spec(1, 1, 2, 2);
  const Trained t(spec, 6000);
  const AlignedSegment& seg = t.run;
  const Window w = WindowAt(seg, spec, 500, 1);
  Eigen::MatrixXd pred;
  ASSERT_TRUE(t.predictor.Predict(w.history, w.plan, &pred, nullptr, nullptr).ok());
  const EngineeringRange yr = spec.output_ranges[0], ur = spec.input_ranges[0];
  const std::vector<double> z = {Scale(seg.values(500, 0), yr), Scale(seg.values(499, 0), yr),
                                 Scale(seg.values(498, 0), yr), Scale(seg.values(500, 1), ur),
                                 Scale(seg.values(499, 1), ur), Scale(seg.values(498, 1), ur)};
  std::vector<double> y(1);
  ASSERT_TRUE(t.predictor.rules().Predict(z, y, nullptr).ok());
  EXPECT_DOUBLE_EQ(pred(0, 0), Unscale(y[0], yr));
  // And it is close to the plant's own next output (the rule set was built on this trajectory).
  EXPECT_NEAR(pred(0, 0), seg.values(501, 0), 0.02);
}

TEST(RawRulePredictor, MultiStepFeedsBackPredictionsAndThePlan) {
  const ModelSpec spec = Spec(1, 1, 1, 1);
  const Trained t(spec, 6000);
  const Window w = WindowAt(t.run, spec, 1000, 10);
  const History& h = w.history;
  Eigen::MatrixXd pred;
  PredictionQuality quality;
  ASSERT_TRUE(t.predictor.Predict(h, w.plan, &pred, nullptr, &quality).ok());
  ASSERT_EQ(pred.cols(), 10);
  // Step by step by hand: each antecedent uses the previous prediction.
  const EngineeringRange yr = spec.output_ranges[0], ur = spec.input_ranges[0];
  double yk = Scale(h.y(0, 1), yr), ykm1 = Scale(h.y(0, 0), yr), ukm1 = Scale(h.u(0, 0), ur);
  for (int i = 0; i < 10; ++i) {
    const double uk = Scale(w.plan(0, i), ur);
    const std::vector<double> z = {yk, ykm1, uk, ukm1};
    std::vector<double> y(1);
    ASSERT_TRUE(t.predictor.rules().Predict(z, y, nullptr).ok());
    EXPECT_DOUBLE_EQ(pred(0, i), Unscale(y[0], yr)) << "step " << i;
    ykm1 = yk;
    yk = y[0];
    ukm1 = uk;
  }
  // On its own training trajectory the 10-step prediction stays within 5 % of the output span
  // (β = 0.12 smooths a lot; this is a sanity bound, not an accuracy figure).
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(pred(0, i), t.run.values(1001 + i, 0), 0.1);
  ASSERT_EQ(quality.coverage.size(), 10);
  EXPECT_EQ(quality.extrapolated_steps, 0);
  EXPECT_GT(quality.coverage.minCoeff(), 0.0);
}

// Jacobian of the engineering-unit prediction with respect to the plan, against central
// differences. Product and soft-min t-norms: smooth away from trapezoid corners.
TEST(RawRulePredictor, JacobianMatchesCentralDifferences) {
  for (TNorm t : {TNorm::kProduct, TNorm::kSoftMin}) {
    for (auto [ny, nu] : {std::pair{1, 1}, std::pair{2, 2}}) {
      ModelSpec spec = Spec(ny, nu, 1, 1);
      spec.rules.t_norm = t;
      spec.rules.beta = 0.2;
      const Trained trained(spec, 3000);
      const RawRulePredictor& p = trained.predictor;
      const int steps = 6;
      Window w = WindowAt(trained.run, spec, 700, steps);
      const History& h = w.history;
      Eigen::MatrixXd& plan = w.plan;
      plan.array() += 0.0123;  // off the training points
      Eigen::MatrixXd pred, jac;
      PredictionQuality quality;
      ASSERT_TRUE(p.Predict(h, plan, &pred, &jac, &quality).ok());
      ASSERT_EQ(quality.extrapolated_steps, 0);
      ASSERT_EQ(jac.rows(), ny * steps);
      ASSERT_EQ(jac.cols(), nu * steps);
      Eigen::MatrixXd no_jac;
      ASSERT_TRUE(p.Predict(h, plan, &no_jac, nullptr, nullptr).ok());
      EXPECT_TRUE(pred.isApprox(no_jac, 1e-13));
      double max_abs = 0.0;
      for (int j = 0; j < steps; ++j) {
        for (int c = 0; c < nu; ++c) {
          const double step = 1e-6 * spec.input_ranges[static_cast<size_t>(c)].span();
          Eigen::MatrixXd up = plan, down = plan, pu, pd;
          up(c, j) += step;
          down(c, j) -= step;
          ASSERT_TRUE(p.Predict(h, up, &pu, nullptr, nullptr).ok());
          ASSERT_TRUE(p.Predict(h, down, &pd, nullptr, nullptr).ok());
          for (int i = 0; i < steps; ++i) {
            for (int r = 0; r < ny; ++r) {
              const double fd = (pu(r, i) - pd(r, i)) / (2 * step);
              const double ad = jac(ny * i + r, nu * j + c);
              max_abs = std::max(max_abs, std::abs(ad));
              EXPECT_NEAR(ad, fd, 1e-5 * std::max(1.0, std::abs(fd)))
                  << "t-norm " << static_cast<int>(t) << " ny " << ny << " row " << ny * i + r
                  << " col " << nu * j + c;
              if (i < j) {  // causality: ŷ_{k+1+i} ignores u_{k+j} for j > i
                EXPECT_EQ(ad, 0.0);
              }
            }
          }
        }
      }
      EXPECT_GT(max_abs, 0.05);  // the plan really moves the prediction
    }
  }
}

TEST(RawRulePredictor, FarFromTheDataStepsAreExtrapolated) {
  const ModelSpec spec = Spec(1, 1, 1, 1);
  const RawRulePredictor p = MakePredictor(spec, 500);
  History h;
  h.y = Eigen::MatrixXd::Constant(1, 2, 1.45);  // y near the top of its range, never seen
  h.u = Eigen::MatrixXd::Constant(1, 1, 0.0);
  const Eigen::MatrixXd plan = Eigen::MatrixXd::Constant(1, 3, 0.0);
  Eigen::MatrixXd pred, jac;
  PredictionQuality quality;
  ASSERT_TRUE(p.Predict(h, plan, &pred, &jac, &quality).ok());
  EXPECT_GE(quality.extrapolated_steps, 1);
  EXPECT_EQ(quality.coverage[0], 0.0);
  EXPECT_TRUE(pred.allFinite());
  EXPECT_TRUE(jac.allFinite());
}

TEST(RawRulePredictor, BadInputNamesTheArgument) {
  const ModelSpec spec = Spec(1, 1, 2, 1);
  const RawRulePredictor p = MakePredictor(spec, 300);
  History h;
  h.y = Eigen::MatrixXd::Constant(1, 3, 0.5);
  h.u = Eigen::MatrixXd::Constant(1, 1, 1.0);
  Eigen::MatrixXd plan = Eigen::MatrixXd::Constant(1, 4, 1.0), pred;
  ASSERT_TRUE(p.Predict(h, plan, &pred, nullptr, nullptr).ok());
  auto message = [&](const History& hh, const Eigen::MatrixXd& pl) {
    const absl::Status s = p.Predict(hh, pl, &pred, nullptr, nullptr);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    return std::string(s.message());
  };
  History short_y = h;
  short_y.y = Eigen::MatrixXd::Constant(1, 2, 0.5);  // orders longer than the history
  EXPECT_NE(message(short_y, plan).find("history.y: must be 1 × 3"), std::string::npos);
  History wide_u = h;
  wide_u.u = Eigen::MatrixXd::Constant(2, 1, 0.5);
  EXPECT_NE(message(wide_u, plan).find("history.u"), std::string::npos);
  Eigen::MatrixXd nan_plan = plan;
  nan_plan(0, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(h, nan_plan).find("plan(0, 2)"), std::string::npos);
  History inf_y = h;
  inf_y.y(0, 1) = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(inf_y, plan).find("history.y(0, 1)"), std::string::npos);
  EXPECT_NE(message(h, Eigen::MatrixXd(1, 0)).find("plan: must be 1 × N with N in [1, 1000]"),
            std::string::npos);
  EXPECT_EQ(p.Predict(h, plan, nullptr, nullptr, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  const RawRulePredictor empty{RawRuleSet()};
  EXPECT_EQ(empty.Predict(h, plan, &pred, nullptr, nullptr).code(),
            absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace fmpc
