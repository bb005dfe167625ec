#include "core/fractal/fractal_predictor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <span>
#include <vector>

#include "core/fractal/fractal_reducer.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "testing/cstr_fractal_tuning.h"
#include "testing/cstr_test_plant.h"

namespace fmpc {
namespace {

using testing::CstrTestPlant;

// The CSTR's output and input ranges, in the argument order of FractalRulePredictor::Create.
std::vector<EngineeringRange> OutputRanges() { return {CstrTestPlant::kOutputRange}; }
std::vector<EngineeringRange> InputRanges() { return {CstrTestPlant::kInputRange}; }

FractalRuleSet CstrSet(const FractalOptions& o, int samples = 2000, uint64_t seed = 1) {
  testing::AprbsOptions a;
  a.seed = seed;
  const testing::CstrRun run =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(samples, a), 1.0));
  auto rules = ExtractIncrementalRules({ScaledSegment{run.y, run.u}}, IncrementalLayout{});
  EXPECT_TRUE(rules.ok());
  auto s = ReduceRules(*rules, o);
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

// A second-order LTI plant, MIMO-capable in form, here 2 × 2:
// y_{k+1} = A1 y_k + A2 y_{k−1} + B1 u_k + B2 u_{k−1}.
struct Lti {
  Eigen::Matrix2d a1{{0.9, 0.05}, {-0.1, 0.7}}, a2{{-0.2, 0.0}, {0.05, -0.1}};
  Eigen::Matrix2d b1{{0.5, 0.1}, {0.0, 0.3}}, b2{{0.2, 0.0}, {0.1, 0.2}};
  ScaledSegment Run(const Eigen::MatrixXd& u) const {
    ScaledSegment s;
    s.u = u;
    s.y = Eigen::MatrixXd::Zero(u.rows(), 2);
    for (Eigen::Index k = 1; k + 1 < u.rows(); ++k) {
      s.y.row(k + 1) = (a1 * s.y.row(k).transpose() + a2 * s.y.row(k - 1).transpose() +
                        b1 * u.row(k).transpose() + b2 * u.row(k - 1).transpose())
                           .transpose();
    }
    return s;
  }
};

Eigen::MatrixXd RandomInputs(int t, int nu, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> level(-1.0, 1.0);
  std::uniform_int_distribution<int> hold(1, 6);
  Eigen::MatrixXd u(t, nu);
  for (int i = 0; i < nu; ++i) {
    double v = 0.0;
    int left = 0;
    for (int k = 0; k < t; ++k) {
      if (left-- <= 0) {
        v = level(rng);
        left = hold(rng);
      }
      u(k, i) = v;
    }
  }
  return u;
}

TEST(Prediction, MultiStepMatchesLinearPlant) {
  const Lti plant;
  const IncrementalLayout layout{2, 2, 3, 3};
  auto rules = ExtractIncrementalRules({plant.Run(RandomInputs(3000, 2, 1))}, layout);
  ASSERT_TRUE(rules.ok());
  FractalOptions fo;
  fo.mode = SimilarityMode::kJoint;
  fo.epsilon = 0.05;
  fo.eta = 1e-9;
  auto s = ReduceRules(*rules, fo);
  ASSERT_TRUE(s.ok());
  EXPECT_LT(s->size(), rules->size());
  ChiOptions co;
  co.variant = ChiVariant::kLocalLinear;
  auto chi = FractalChi::Create(*s, co);
  ASSERT_TRUE(chi.ok()) << chi.status();
  const ScaledSegment test = plant.Run(RandomInputs(400, 2, 2));
  const Eigen::VectorXd span = test.y.colwise().maxCoeff() - test.y.colwise().minCoeff();
  double worst = 0.0;
  for (int k = 3; k + 10 < test.y.rows(); k += 3) {
    Eigen::MatrixXd yh = test.y.middleRows(k - 3, 4).transpose();  // ny × (n+1)
    Eigen::MatrixXd uh = test.u.middleRows(k - 3, 3).transpose();  // nu × m
    Eigen::MatrixXd plan = test.u.middleRows(k, 10).transpose();
    Eigen::MatrixXd out(2, 10);
    chi->Predict(yh.data(), uh.data(), plan.data(), 10, out.data(), nullptr);
    for (int i = 0; i < 2; ++i) {
      worst = std::max(worst, std::abs(out(i, 9) - test.y(k + 10, i)) / span[i]);
    }
  }
  EXPECT_LE(worst, 1e-3);
}

// The NMPC's gradients: Jacobian against central differences where χ is smooth.
void CheckJacobian(const ChiOptions& co, const FractalOptions& fo) {
  auto pred = FractalRulePredictor::Create(CstrSet(fo), OutputRanges(), InputRanges(), co);
  ASSERT_TRUE(pred.ok()) << pred.status();
  testing::AprbsOptions a;
  a.seed = 99;
  const testing::CstrRun run = testing::SimulateCstr(testing::Aprbs(400, a), 1.0);
  int checked = 0, smooth = 0;
  for (int k = 20; k + 10 < run.y.rows(); k += 23) {
    History h{run.y.middleRows(k - 3, 4).transpose(), run.u.middleRows(k - 3, 3).transpose()};
    const Eigen::MatrixXd plan = run.u.middleRows(k, 10).transpose();
    Eigen::MatrixXd p, jac;
    ASSERT_TRUE((*pred)->Predict(h, plan, &p, &jac, nullptr).ok());
    ASSERT_EQ(jac.rows(), 10);
    ASSERT_EQ(jac.cols(), 10);
    for (int j = 0; j < 10; ++j) {
      Eigen::VectorXd fd[2];
      for (int t = 0; t < 2; ++t) {
        const double step = t == 0 ? 1e-4 : 5e-5;  // K
        Eigen::MatrixXd up = plan, dn = plan, pu, pd;
        up(0, j) += step;
        dn(0, j) -= step;
        ASSERT_TRUE((*pred)->Predict(h, up, &pu, nullptr, nullptr).ok());
        ASSERT_TRUE((*pred)->Predict(h, dn, &pd, nullptr, nullptr).ok());
        fd[t] = (pu - pd).reshaped() / (2 * step);
      }
      const double scale = std::max(fd[0].norm(), 1e-8);
      ++checked;
      // Two step sizes that disagree mean a kink (a membership corner) inside the stencil.
      if ((fd[0] - fd[1]).norm() > 1e-7 * scale) continue;
      ++smooth;
      EXPECT_LE((jac.col(j) - fd[1]).norm(), 1e-5 * scale) << "k " << k << " j " << j;
    }
  }
  EXPECT_GT(smooth, checked / 3);  // many points are smooth: the check is not vacuous
}

TEST(Prediction, JacobianMatchesCentralDifferencesLocalLinear) {
  ChiOptions co;
  co.variant = ChiVariant::kLocalLinear;
  co.context_width = 0.15;
  CheckJacobian(co, FractalOptions{});
}

TEST(Prediction, JacobianMatchesCentralDifferencesScheduledLinear) {
  ChiOptions co;
  co.variant = ChiVariant::kScheduledLinear;
  co.context_width = 0.15;
  co.context_filter = 0.85;
  CheckJacobian(co, FractalOptions{});
}

TEST(Prediction, JacobianMatchesCentralDifferencesAverage) {
  CheckJacobian(ChiOptions{}, FractalOptions{});
}

// The worst relative disagreement of the Jacobian with central differences over random plans
// (levels anywhere in the input range, so the plans cross the places where the ranked
// neighbourhood switches).
double WorstJacobianError(const ChiOptions& co, int plans) {
  auto pred =
      FractalRulePredictor::Create(CstrSet(FractalOptions{}), OutputRanges(), InputRanges(), co);
  EXPECT_TRUE(pred.ok()) << pred.status();
  if (!pred.ok()) return std::numeric_limits<double>::infinity();
  // What the NMPC's solver choice reads (MoveSolver::kAuto).
  EXPECT_EQ((*pred)->IsSmooth(), co.bandwidth > 0.0);
  testing::AprbsOptions a;
  a.seed = 98;
  const testing::CstrRun run = testing::SimulateCstr(testing::Aprbs(600, a), 1.0);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> row(10, 580);
  std::uniform_real_distribution<double> level(CstrTestPlant::kTiLo, CstrTestPlant::kTiHi);
  constexpr int kSteps = 10;
  constexpr double kStep = 1e-4;  // K
  double worst = 0.0;
  for (int p = 0; p < plans; ++p) {
    const int k = row(rng);
    History h{run.y.middleRows(k - 3, 4).transpose(), run.u.middleRows(k - 3, 3).transpose()};
    Eigen::MatrixXd plan(1, kSteps);
    for (int j = 0; j < kSteps; ++j) plan(0, j) = level(rng);
    Eigen::MatrixXd y, jac;
    EXPECT_TRUE((*pred)->Predict(h, plan, &y, &jac, nullptr).ok());
    const int j = p % kSteps;  // one planned input per plan keeps the test quick
    auto central = [&](double step) {
      Eigen::MatrixXd up = plan, dn = plan, pu, pd;
      up(0, j) += step;
      dn(0, j) -= step;
      EXPECT_TRUE((*pred)->Predict(h, up, &pu, nullptr, nullptr).ok());
      EXPECT_TRUE((*pred)->Predict(h, dn, &pd, nullptr, nullptr).ok());
      return Eigen::VectorXd((pu - pd).reshaped() / (2 * step));
    };
    // Richardson: the h² error of the two central differences cancels.
    const Eigen::VectorXd fd = (4.0 * central(kStep / 2) - central(kStep)) / 3.0;
    const double scale = std::max(1e-6, jac.col(j).cwiseAbs().maxCoeff());
    worst = std::max(worst, (jac.col(j) - fd).cwiseAbs().maxCoeff() / scale);
  }
  return worst;
}

// With a fixed bandwidth χ is continuously differentiable: the Jacobian agrees with central
// differences everywhere; the ranked neighbourhood's switches break that agreement on the same
// plans.
TEST(Prediction, BandwidthChiIsSmoothInPlan) {
  ChiOptions co;
  co.variant = ChiVariant::kLocalLinear;
  co.context_width = 0.15;
  co.context_filter = 0.78;
  ChiOptions fixed = co;
  fixed.bandwidth = 0.7;
  EXPECT_LT(WorstJacobianError(fixed, 1000), 1e-4);
  EXPECT_GT(WorstJacobianError(co, 1000), 1e-2);
}

TEST(Prediction, BadInputIsInvalidArgument) {
  auto pred = FractalRulePredictor::Create(CstrSet(FractalOptions{}, 500), OutputRanges(),
                                           InputRanges(), ChiOptions{});
  ASSERT_TRUE(pred.ok());
  History h{Eigen::MatrixXd::Constant(1, 4, 0.5), Eigen::MatrixXd::Constant(1, 3, 427.0)};
  Eigen::MatrixXd plan = Eigen::MatrixXd::Constant(1, 10, 427.0), p;
  PredictionQuality q;
  ASSERT_TRUE((*pred)->Predict(h, plan, &p, nullptr, &q).ok());
  EXPECT_EQ(q.coverage.size(), 10);
  auto code = [&](const History& hh, const Eigen::MatrixXd& pl) {
    return (*pred)->Predict(hh, pl, &p, nullptr, nullptr).code();
  };
  History bad = h;
  bad.y(0, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(code(bad, plan), absl::StatusCode::kInvalidArgument);
  bad = h;
  bad.y.resize(1, 3);
  EXPECT_EQ(code(bad, plan), absl::StatusCode::kInvalidArgument);
  bad = h;
  bad.u.resize(2, 3);
  EXPECT_EQ(code(bad, plan), absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXd inf_plan = plan;
  inf_plan(0, 4) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(code(h, inf_plan), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code(h, Eigen::MatrixXd(1, 0)), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code(h, Eigen::MatrixXd::Constant(1, 1000, 427.0)), absl::StatusCode::kInvalidArgument);
  // Bad options and ranges.
  for (int field = 0; field < 6; ++field) {
    ChiOptions co;
    if (field == 0) co.ridge = 0.0;
    if (field == 1) co.increment_noise = -1.0;
    if (field == 2) co.context_filter = 1.5;
    if (field == 3) co.core = 0.3, co.support = 0.2;
    if (field == 4) co.bandwidth = 1.0;
    if (field == 5) co.bandwidth = 0.5, co.neighbors = 8;
    EXPECT_EQ(FractalRulePredictor::Create(CstrSet(FractalOptions{}, 300), OutputRanges(),
                                           InputRanges(), co)
                  .status()
                  .code(),
              absl::StatusCode::kInvalidArgument)
        << field;
  }
  std::vector<EngineeringRange> empty_span = InputRanges();
  empty_span[0].hi = empty_span[0].lo;
  const absl::Status refused =
      FractalRulePredictor::Create(CstrSet(FractalOptions{}, 300), OutputRanges(), empty_span,
                                   ChiOptions{})
          .status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("input_ranges[0]"), absl::string_view::npos) << refused;
}

}  // namespace
}  // namespace fmpc

namespace fmpc {
namespace {

// Fig. 10 on the CSTR: rules built at A_i = 1.00, tested at A_i = 1.05. R1 knows the operating
// level but not the disturbance; χ(S) is disturbance-invariant.
TEST(Prediction, FractalBeatsRawOffDesign) {
  testing::AprbsOptions a;
  a.seed = 1;
  const testing::CstrRun id =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(2000, a), 1.0));
  a.seed = 2;
  const testing::CstrRun off =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(300, a), 1.05));
  ModelSpec spec;
  spec.output_tags = {"R"};
  spec.input_tags = {"Ti"};
  spec.output_ranges = {EngineeringRange{CstrTestPlant::kRLo, CstrTestPlant::kRHi}};
  spec.input_ranges = {EngineeringRange{CstrTestPlant::kTiLo, CstrTestPlant::kTiHi}};
  spec.ts_us = 15'000'000;
  spec.output_order = 3;
  spec.input_order = 3;
  Eigen::MatrixXd seg(id.y.rows(), 2);
  seg << id.y, id.u;
  auto r1 = RawRuleSet::BuildFromScaled(spec, std::span<const Eigen::MatrixXd>(&seg, 1));
  ASSERT_TRUE(r1.ok()) << r1.status();
  auto rules = ExtractIncrementalRules({ScaledSegment{id.y, id.u}}, IncrementalLayout{});
  ASSERT_TRUE(rules.ok());
  FractalOptions fo;  // joint, ε = 0.05
  auto s = ReduceRules(*rules, fo);
  ASSERT_TRUE(s.ok());
  auto chi = FractalChi::Create(*s, testing::CstrChiOptions());
  ASSERT_TRUE(chi.ok());
  double se_raw = 0.0, se_fractal = 0.0;
  int count = 0;
  for (int k = 3; k + 10 < off.y.rows(); ++k) {
    double yh[4], uh[3], plan[10], o_raw[10], o_fr[10];
    for (int j = 0; j < 4; ++j) yh[j] = off.y(k - 3 + j, 0);
    for (int j = 0; j < 3; ++j) uh[j] = off.u(k - 3 + j, 0);
    for (int j = 0; j < 10; ++j) plan[j] = off.u(k + j, 0);
    SimulateRawRules(*r1, yh, uh, plan, 10, o_raw, nullptr);
    chi->Predict(yh, uh, plan, 10, o_fr, nullptr);
    se_raw += std::pow(o_raw[9] - off.y(k + 10, 0), 2);
    se_fractal += std::pow(o_fr[9] - off.y(k + 10, 0), 2);
    ++count;
  }
  const double rmse_raw = std::sqrt(se_raw / count), rmse_fractal = std::sqrt(se_fractal / count);
  EXPECT_LT(2.0 * rmse_fractal, rmse_raw) << "fractal " << rmse_fractal << " raw " << rmse_raw;
  EXPECT_LT(rmse_fractal, 0.03);  // and good in absolute terms (scaled units)
}

}  // namespace
}  // namespace fmpc

#include "core/fractal/hybrid_predictor.h"

namespace fmpc {
namespace {

// A predictor answering a constant trajectory and Jacobian with a given coverage.
class FakePredictor : public Predictor {
 public:
  FakePredictor(double value, double coverage) : value_(value), coverage_(coverage) {}
  int ny() const override { return 1; }
  int nu() const override { return 1; }
  int output_order() const override { return 3; }
  int input_order() const override { return 3; }
  absl::Status Predict(const History&, const Eigen::MatrixXd& plan, Eigen::MatrixXd* p,
                       Eigen::MatrixXd* j, PredictionQuality* q) const override {
    *p = Eigen::MatrixXd::Constant(1, plan.cols(), value_);
    if (j != nullptr) *j = Eigen::MatrixXd::Constant(plan.cols(), plan.cols(), value_);
    if (q != nullptr) q->coverage = Eigen::VectorXd::Constant(plan.cols(), coverage_);
    return absl::OkStatus();
  }

 private:
  double value_, coverage_;
};

TEST(HybridPredictor, BlendsByRawCoverage) {
  for (double w : {0.0, 0.25, 1.0}) {
    auto h = HybridRulePredictor::Create(std::make_shared<FakePredictor>(2.0, w),
                                         std::make_shared<FakePredictor>(6.0, 1.0));
    ASSERT_TRUE(h.ok());
    Eigen::MatrixXd p, j;
    PredictionQuality q;
    History hist{Eigen::MatrixXd::Zero(1, 4), Eigen::MatrixXd::Zero(1, 3)};
    ASSERT_TRUE((*h)->Predict(hist, Eigen::MatrixXd::Zero(1, 5), &p, &j, &q).ok());
    EXPECT_DOUBLE_EQ(p(0, 4), w * 2.0 + (1 - w) * 6.0);
    EXPECT_DOUBLE_EQ(j(3, 1), w * 2.0 + (1 - w) * 6.0);
  }
  EXPECT_FALSE(HybridRulePredictor::Create(nullptr, std::make_shared<FakePredictor>(1, 1)).ok());
}

}  // namespace
}  // namespace fmpc

namespace fmpc {
namespace {

// A model fitted on clean data amplifies the noise of a measured window; the noise-aware fit
// (ChiOptions::increment_noise) does not.
TEST(Prediction, NoiseAwareFitToleratesNoisyWindows) {
  const FractalRuleSet s = CstrSet(FractalOptions{}, 2000, 1);
  testing::AprbsOptions a;
  a.seed = 2;
  const std::vector<double> u = testing::Aprbs(300, a);
  const testing::CstrRun noisy = testing::ScaleCstrRun(testing::SimulateCstr(u, 1.0, 0.01, 3));
  const testing::CstrRun clean = testing::ScaleCstrRun(testing::SimulateCstr(u, 1.0));
  auto rmse = [&](double increment_noise) {
    ChiOptions co;
    co.variant = ChiVariant::kScheduledLinear;
    co.context_width = 0.15;
    co.context_filter = 0.85;
    co.increment_noise = increment_noise;
    auto chi = FractalChi::Create(s, co);
    EXPECT_TRUE(chi.ok());
    double se = 0.0;
    int count = 0;
    for (int k = 3; k + 10 < noisy.y.rows(); ++k) {
      double yh[4], uh[3], plan[10], out[10];
      for (int j = 0; j < 4; ++j) yh[j] = noisy.y(k - 3 + j, 0);
      for (int j = 0; j < 3; ++j) uh[j] = noisy.u(k - 3 + j, 0);
      for (int j = 0; j < 10; ++j) plan[j] = noisy.u(k + j, 0);
      chi->Predict(yh, uh, plan, 10, out, nullptr);
      se += std::pow(out[9] - clean.y(k + 10, 0), 2);
      ++count;
    }
    return std::sqrt(se / count);
  };
  const double plain = rmse(0.0), aware = rmse(std::sqrt(2.0) * 0.01);
  EXPECT_LT(3.0 * aware, plain) << "aware " << aware << " plain " << plain;
  EXPECT_LT(aware, 0.08);
}

}  // namespace
}  // namespace fmpc

namespace fmpc {
namespace {

// A joint-mode S of `size` representatives clustered around a few random directions (SISO,
// n = m = 3: known part p = 6), counts 1, no scales.
FractalRuleSet ClusteredSet(int size, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  FractalRuleSet s;
  s.layout = IncrementalLayout{};
  s.options = FractalOptions{};
  const int dim = s.layout.dim();
  Eigen::MatrixXd centres(dim, 40);
  for (Eigen::Index i = 0; i < centres.size(); ++i) centres.data()[i] = g(rng);
  s.x.resize(dim, size);
  for (int j = 0; j < size; ++j) {
    s.x.col(j) =
        (centres.col(j % 40) + 0.08 * Eigen::VectorXd::NullaryExpr(dim, [&] { return g(rng); })) *
        (0.05 + 0.01 * std::abs(g(rng)));
  }
  s.u_level = Eigen::MatrixXd::Constant(1, size, 0.5);
  s.y_level = Eigen::MatrixXd::Constant(1, size, 0.5);
  s.count.assign(static_cast<size_t>(size), 1);
  s.quiescent.assign(static_cast<size_t>(size), 0);
  s.group.assign(static_cast<size_t>(size), 0);
  s.scale_offsets.assign(static_cast<size_t>(size) + 1, 0);
  return s;
}

// χ average, eq. 9 over every representative in ascending order (the reference for the
// candidate search: the cap scan of small sets and the k-d tree of large ones must both find
// every representative that can fire).
double ReferenceAverage(const FractalRuleSet& s, const ChiOptions& o, const Eigen::VectorXd& q) {
  const IncrementalLayout& l = s.layout;
  const int p = l.h_size() + l.c_size();
  const double core = s.options.epsilon, support = 3.0 * core;
  double den = 0.0, num = 0.0;
  for (int j = 0; j < s.size(); ++j) {
    const Eigen::VectorXd k = s.x.col(j).segment(l.h_offset(), p);
    const double cs = (k / k.norm()).dot(q / q.norm());
    if (cs * cs <= 1.0 - support * support) continue;
    const double dot = q.dot(k);
    double mu = 1.0;
    if (std::sqrt(std::max(0.0, 1.0 - cs * cs)) > core) {
      const double r = std::sqrt(1.0 - dot * dot / (q.squaredNorm() * k.squaredNorm()));
      mu = r <= core ? 1.0 : r >= support ? 0.0 : (support - r) / (support - core);
    }
    if (!(mu > 0.0)) continue;
    den += mu;
    num += mu * (dot / k.squaredNorm()) * s.x(l.o_offset(), j);
  }
  (void)o;
  if (den > 0.0) return num / den;
  // Nothing fired: the best-aligned representative (the first of equals), scaled.
  int best = 0;
  double best_c2 = -1.0;
  for (int j = 0; j < s.size(); ++j) {
    const Eigen::VectorXd k = s.x.col(j).segment(l.h_offset(), p);
    const double cs = (k / k.norm()).dot(q / q.norm());
    if (cs * cs > best_c2) {
      best_c2 = cs * cs;
      best = j;
    }
  }
  const Eigen::VectorXd k = s.x.col(best).segment(l.h_offset(), p);
  return q.dot(k) / k.squaredNorm() * s.x(l.o_offset(), best);
}

TEST(Prediction, AverageCandidateSearchFindsEveryFiringRepresentative) {
  // 600 representatives: the cap scan; 6000: the k-d tree (above FractalChi's scan limit).
  for (int size : {600, 6000}) {
    const FractalRuleSet s = ClusteredSet(size, 31u + static_cast<uint64_t>(size));
    ChiOptions o;
    auto chi = FractalChi::Create(s, o);
    ASSERT_TRUE(chi.ok()) << chi.status();
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0.0, 1.0);
    int fired = 0;
    for (int t = 0; t < 300; ++t) {
      // Near a representative, either sign, at another scale.
      const int j = static_cast<int>(rng() % static_cast<uint64_t>(size));
      Eigen::VectorXd q = s.x.col(j).segment(1, 6);
      q += 0.04 * q.norm() * Eigen::VectorXd::NullaryExpr(6, [&] { return g(rng); });
      q *= (t % 2 == 0 ? 1.0 : -1.0) * (0.5 + std::abs(g(rng)));
      // Every fourth query far from everything: the "nothing fired" fallback.
      if (t % 4 == 3) q = Eigen::VectorXd::NullaryExpr(6, [&] { return g(rng); });
      const double ref = ReferenceAverage(s, chi->options(), q);
      double o_step = 0.0;
      const double u_level = 0.5;
      const ChiStepInfo info = chi->Increment(q.data(), q.data() + 3, &u_level, &o_step);
      if (!info.extrapolated) ++fired;
      EXPECT_NEAR(o_step, ref, 1e-12 * (1.0 + std::abs(ref))) << "size " << size << " query " << t;
    }
    EXPECT_GT(fired, 150) << size;
  }
}

}  // namespace
}  // namespace fmpc
