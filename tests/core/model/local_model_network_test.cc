// The anchored local model network: what it reduces to, that its Jacobian is exact everywhere,
// that a horizon does not depend on how it is split into calls, that it stays bounded in free
// run where the ARX does, that its coverage says where the data were, and its encoding.
#include "core/model/local_model_network.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "core/model/arx.h"
#include "core/model/model_pipeline.h"
#include "core/model/validation.h"
#include "gtest/gtest.h"
#include "testing/cstr_test_plant.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

using testing::CstrTestPlant;

ModelSpec CstrSpec() {
  return testing::SpecOf({{"R", CstrTestPlant::kOutputRange}},
                         {{"T_i", CstrTestPlant::kInputRange}},
                         static_cast<int64_t>(CstrTestPlant::kTs * 1e6), 3, 3);
}

// An APRBS run of the RK4 CSTR at disturbance a_i, as one grid segment (outputs, inputs).
AlignedSegment CstrRun(int rows, uint64_t seed, double a_i, double lo = 405.0, double hi = 432.0) {
  testing::AprbsOptions o;
  o.seed = seed;
  o.lo = lo;
  o.hi = hi;
  const testing::CstrRun run = testing::SimulateCstr(testing::Aprbs(rows, o), a_i);
  AlignedSegment seg;
  seg.ts_us = static_cast<int64_t>(CstrTestPlant::kTs * 1e6);
  seg.values.resize(rows, 2);
  seg.values << run.y, run.u;
  return seg;
}

LocalModelNetworkOptions Fixed(int centers, double anchor) {
  LocalModelNetworkOptions o;
  o.centers = centers;
  o.anchor = anchor;
  o.choose_structure = false;
  o.max_horizon = 1000;
  return o;
}

// The window at row k of a segment: y_{k−n} … y_k, u_{k−m} … u_{k−1}.
History WindowOf(const AlignedSegment& seg, int k, int n, int m) {
  History h;
  h.y = seg.values.block(k - n, 0, n + 1, 1).transpose();
  h.u = seg.values.block(k - m, 1, m, 1).transpose();
  return h;
}

TEST(LocalModelNetwork, OneCentreFullyAnchoredIsTheArx) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(1500, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(1, 1.0));
  ASSERT_TRUE(net.ok()) << net.status();
  absl::StatusOr<LinearPredictor> arx = FitArx(spec, {&ident, 1});
  ASSERT_TRUE(arx.ok()) << arx.status();
  // Equal up to the two solvers' treatment of the nearly collinear lags: one step to 1e-5 of the
  // span (a hundredth of either's one-step error), within 1e-3 of it after 50 steps.
  const double span = CstrTestPlant::kRHi - CstrTestPlant::kRLo;
  const AlignedSegment fresh = CstrRun(200, 5, 1.0);
  for (int k = 10; k < 150; k += 7) {
    const History h = WindowOf(fresh, k, 3, 3);
    const Eigen::MatrixXd plan = fresh.values.block(k, 1, 50, 1).transpose();
    Eigen::MatrixXd a, b;
    ASSERT_TRUE(net->Predict(h, plan, &a, nullptr, nullptr).ok());
    ASSERT_TRUE(arx->Predict(h, plan, &b, nullptr, nullptr).ok());
    EXPECT_LT(std::abs(a(0, 0) - b(0, 0)), 1e-5 * span) << "window at " << k;
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-3 * span) << "window at " << k;
  }
}

TEST(Prediction, SmoothInPlan) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(2000, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(16, 0.3));
  ASSERT_TRUE(net.ok()) << net.status();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> level(CstrTestPlant::kTiLo, CstrTestPlant::kTiHi);
  std::uniform_int_distribution<int> row(10, 1990);
  constexpr int kPlans = 1000;
  constexpr int kSteps = 10;
  constexpr double kStep = 1e-4;  // K, central-difference step on one planned input
  double worst = 0.0;
  for (int p = 0; p < kPlans; ++p) {
    const History h = WindowOf(ident, row(rng), 3, 3);
    Eigen::MatrixXd plan(1, kSteps);
    for (int j = 0; j < kSteps; ++j) plan(0, j) = level(rng);
    Eigen::MatrixXd y, jac;
    ASSERT_TRUE(net->Predict(h, plan, &y, &jac, nullptr).ok());
    for (int j = 0; j < kSteps; ++j) {
      Eigen::MatrixXd up = plan, down = plan, y_up, y_down;
      up(0, j) += kStep;
      down(0, j) -= kStep;
      ASSERT_TRUE(net->Predict(h, up, &y_up, nullptr, nullptr).ok());
      ASSERT_TRUE(net->Predict(h, down, &y_down, nullptr, nullptr).ok());
      const Eigen::VectorXd fd = ((y_up - y_down) / (2.0 * kStep)).row(0).transpose();
      const double scale = std::max(1e-6, jac.col(j).cwiseAbs().maxCoeff());
      worst = std::max(worst, (jac.col(j) - fd).cwiseAbs().maxCoeff() / scale);
    }
  }
  EXPECT_LT(worst, 1e-5) << "worst relative Jacobian error over " << kPlans << " random plans";
}

TEST(FreeRun, ChainedEqualsSingleCall) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(2000, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(16, 0.3));
  ASSERT_TRUE(net.ok()) << net.status();
  const AlignedSegment fresh = CstrRun(400, 9, 1.0);
  const History start = WindowOf(fresh, 5, 3, 3);
  const Eigen::MatrixXd plan = fresh.values.block(5, 1, 200, 1).transpose();
  Eigen::MatrixXd whole;
  ASSERT_TRUE(net->Predict(start, plan, &whole, nullptr, nullptr).ok());
  for (int piece : {50, 7, 1}) {
    History h = start;
    Eigen::MatrixXd chained(1, 200);
    for (int at = 0; at < 200; at += piece) {
      const int len = std::min(piece, 200 - at);
      Eigen::MatrixXd part;
      ASSERT_TRUE(net->Predict(h, plan.middleCols(at, len), &part, nullptr, nullptr).ok());
      chained.middleCols(at, len) = part;
      // The next call's window: the predictions and the plan so far, newest last.
      Eigen::MatrixXd ys(1, 4 + at + len), us(1, 3 + at + len);
      ys << start.y, chained.leftCols(at + len);
      us << start.u, plan.leftCols(at + len);
      h.y = ys.rightCols(4);
      h.u = us.rightCols(3);
    }
    EXPECT_LT((chained - whole).cwiseAbs().maxCoeff(), 1e-12) << "pieces of " << piece;
  }
}

// The pipeline's network (structure chosen by its inner validation, server defaults otherwise)
// against the ARX fitted on the same rows, on a fresh run at the design: bounded, and well
// below the ARX in free run (off the design both lose the level alike; docs/MODEL.md).
TEST(LocalModelNetwork, FreeRunBeatsTheArxOnTheCstrAtDesign) {
  ModelDefinition d;
  d.spec = CstrSpec();
  d.max_hold_us = 3 * d.spec.ts_us;
  d.predictor = PredictorKind::kLocalModelNetwork;
  d.validation.holdout_fraction = 0.0;
  d.max_horizon = 1000;
  absl::StatusOr<BuiltModel> built = BuildModelFromSegments(d, {CstrRun(4000, 1, 1.0)});
  ASSERT_TRUE(built.ok()) << built.status();
  absl::StatusOr<std::shared_ptr<const Predictor>> net = MakePredictor(d, built->encodings);
  ASSERT_TRUE(net.ok()) << net.status();
  absl::StatusOr<LinearPredictor> arx = DecodeArx(built->encodings.arx_blob, d.spec);
  ASSERT_TRUE(arx.ok()) << arx.status();
  const AlignedSegment fresh = CstrRun(1500, 101, 1.0);
  const PredictorScore mine = ScorePredictor(**net, {&fresh, 1}, d.spec, d.validation);
  const PredictorScore base = ScorePredictor(*arx, {&fresh, 1}, d.spec, d.validation);
  EXPECT_LE(mine.worst_pct.free_run, 0.8 * base.worst_pct.free_run);
  EXPECT_LE(mine.worst_pct.horizon, base.worst_pct.horizon);
}

// Coverage on windows of a fresh run inside the identification range, and on windows whose
// operating point lies 20 % of span beyond anything the data showed.
TEST(Coverage, InRangeWindowsAreCovered) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(4000, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(8, 1.0));
  ASSERT_TRUE(net.ok()) << net.status();
  const AlignedSegment fresh = CstrRun(1000, 77, 1.0);
  std::vector<double> coverage;
  for (int k = 10; k + 1 < 1000; k += 5) {
    const History h = WindowOf(fresh, k, 3, 3);
    PredictionQuality q;
    Eigen::MatrixXd y;
    ASSERT_TRUE(net->Predict(h, fresh.values.block(k, 1, 1, 1), &y, nullptr, &q).ok());
    coverage.push_back(q.coverage[0]);
  }
  std::nth_element(coverage.begin(), coverage.begin() + coverage.size() / 2, coverage.end());
  EXPECT_GE(coverage[coverage.size() / 2], 0.8);
}

TEST(Coverage, OutOfRangeIsFlagged) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(4000, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(8, 1.0));
  ASSERT_TRUE(net.ok()) << net.status();
  const double u_span = CstrTestPlant::kTiHi - CstrTestPlant::kTiLo;
  const double y_span = CstrTestPlant::kRHi - CstrTestPlant::kRLo;
  const double u_top = ident.values.col(1).maxCoeff();
  const double y_top = ident.values.col(0).maxCoeff();
  const double u_bottom = ident.values.col(1).minCoeff();
  const double y_bottom = ident.values.col(0).minCoeff();
  // Above the data in the input, below it in the output, and both at once.
  const std::vector<std::pair<double, double>> points = {
      {y_top, u_top + 0.2 * u_span},
      {y_bottom - 0.2 * y_span, u_bottom},
      {y_top + 0.2 * y_span, u_top + 0.2 * u_span},
  };
  for (const auto& [y, u] : points) {
    History h;
    h.y = Eigen::MatrixXd::Constant(1, 4, y);
    h.u = Eigen::MatrixXd::Constant(1, 3, u);
    PredictionQuality q;
    Eigen::MatrixXd out;
    ASSERT_TRUE(net->Predict(h, Eigen::MatrixXd::Constant(1, 1, u), &out, nullptr, &q).ok());
    EXPECT_LE(q.coverage[0], 0.2) << "y " << y << " u " << u;
    EXPECT_EQ(q.extrapolated_steps, 1) << "y " << y << " u " << u;
  }
}

TEST(LocalModelNetwork, EncodingRoundTripsAndDetectsCorruption) {
  const ModelSpec spec = CstrSpec();
  const AlignedSegment ident = CstrRun(1500, 1, 1.0);
  absl::StatusOr<LocalModelNetwork> net = LocalModelNetwork::Fit(spec, {&ident, 1}, Fixed(4, 0.3));
  ASSERT_TRUE(net.ok()) << net.status();
  const std::string blob = net->Encode();
  absl::StatusOr<LocalModelNetwork> back = LocalModelNetwork::Decode(blob, spec, 1000);
  ASSERT_TRUE(back.ok()) << back.status();
  const History h = WindowOf(ident, 100, 3, 3);
  const Eigen::MatrixXd plan = ident.values.block(100, 1, 30, 1).transpose();
  Eigen::MatrixXd a, b;
  ASSERT_TRUE(net->Predict(h, plan, &a, nullptr, nullptr).ok());
  ASSERT_TRUE(back->Predict(h, plan, &b, nullptr, nullptr).ok());
  EXPECT_EQ(a, b);
  std::string bad = blob;
  bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x5a);
  EXPECT_EQ(LocalModelNetwork::Decode(bad, spec, 1000).status().code(),
            absl::StatusCode::kDataLoss);
  ModelSpec other = spec;
  other.output_order = 2;
  EXPECT_EQ(LocalModelNetwork::Decode(blob, other, 1000).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(LocalModelNetwork, OptionsNameTheField) {
  LocalModelNetworkOptions o;
  o.anchor = 1.5;
  EXPECT_NE(o.Validate().message().find("lmn.anchor"), absl::string_view::npos);
  o = {};
  o.centers = 0;
  EXPECT_NE(o.Validate().message().find("lmn.centers"), absl::string_view::npos);
  o = {};
  o.bias_carry = -0.1;
  EXPECT_NE(o.Validate().message().find("lmn.bias_carry"), absl::string_view::npos);
}

}  // namespace
}  // namespace fmpc
