#include "core/rules/raw_rule_set.h"

#include <bit>
#include <cmath>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "core/autodiff/jet.h"
#include "core/rules/fuzzy.h"
#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

ModelSpec Spec(int ny, int nu, int n, int m) {
  ModelSpec s = testing::NumberedSpec(ny, nu, n, m);
  s.rules.alpha = 0.0;
  s.rules.beta = 0.1;
  return s;
}

// A first-order plant y+ = 0.8 y + 0.2 u driven by a deterministic input, as a scaled segment.
Eigen::MatrixXd FirstOrder(int rows, double y0, int seed) {
  Eigen::MatrixXd seg(rows, 2);
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double y = y0;
  for (int k = 0; k < rows; ++k) {
    seg(k, 1) = u(rng);
    seg(k, 0) = y;
    y = 0.8 * y + 0.2 * seg(k, 1);
  }
  return seg;
}

void ExpectBitEqual(std::span<const double> a, std::span<const double> b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(std::bit_cast<uint64_t>(a[i]), std::bit_cast<uint64_t>(b[i])) << "element " << i;
  }
}

TEST(RawRuleSet, WindowsFollowTheAntecedentOrderAndNeverSpanSegments) {
  const ModelSpec spec = Spec(1, 1, 2, 1);  // a = [y_k, y_{k-1}, y_{k-2}, u_k, u_{k-1}]
  Eigen::MatrixXd s0(5, 2), s1(4, 2);
  s0 << 0.0, 10, 0.1, 11, 0.2, 12, 0.3, 13, 0.4, 14;
  s1 << 0.5, 20, 0.6, 21, 0.7, 22, 0.8, 23;
  s0.col(1) /= 100.0;
  s1.col(1) /= 100.0;
  const std::vector<Eigen::MatrixXd> segs = {s0, s1};
  RawRuleBuildSummary sum;
  auto set = RawRuleSet::BuildFromScaled(spec, segs, &sum);
  ASSERT_TRUE(set.ok()) << set.status();
  // Segment 0: k = 2, 3 (k + 1 ≤ 4); segment 1: k = 2.
  ASSERT_EQ(set->size(), 3);
  EXPECT_EQ(sum.windows, 3);
  EXPECT_EQ(sum.rules, 3);
  const std::vector<double> a0 = {0.2, 0.1, 0.0, 0.12, 0.11};
  ExpectBitEqual(set->antecedent(0), a0);
  EXPECT_EQ(set->consequent(0)[0], 0.3);
  const std::vector<double> a2 = {0.7, 0.6, 0.5, 0.22, 0.21};
  ExpectBitEqual(set->antecedent(2), a2);
  EXPECT_EQ(set->consequent(2)[0], 0.8);
  EXPECT_EQ(set->counts()[1], 1u);
}

TEST(RawRuleSet, MimoRulesCarryEveryChannel) {
  const ModelSpec spec = Spec(2, 2, 1, 0);  // a = [y_k(2), y_{k-1}(2), u_k(2)]
  Eigen::MatrixXd seg(3, 4);
  seg << 0.1, 0.2, 0.3, 0.4,  //
      0.5, 0.6, 0.7, 0.8,     //
      0.9, 1.0, 0.0, 0.05;
  const std::vector<Eigen::MatrixXd> segs = {seg};
  auto set = RawRuleSet::BuildFromScaled(spec, segs);
  ASSERT_TRUE(set.ok()) << set.status();
  ASSERT_EQ(set->size(), 1);
  ASSERT_EQ(set->dim(), 6);
  ASSERT_EQ(set->ny(), 2);
  const std::vector<double> a = {0.5, 0.6, 0.1, 0.2, 0.7, 0.8};
  ExpectBitEqual(set->antecedent(0), a);
  const std::vector<double> c = {0.9, 1.0};
  ExpectBitEqual(set->consequent(0), c);
}

TEST(RawRuleSet, QuantizationMergesRulesOfOneCell) {
  ModelSpec spec = Spec(1, 1, 0, 0);  // a = [y_k, u_k]
  spec.rules.quantization_step = 0.1;
  Eigen::MatrixXd seg(5, 2);
  // Windows: (0.21, 0.5)→0.30, (0.30, 0.5)→0.19, (0.19, 0.52)→0.50, (0.50, 0.9)→0.1
  seg << 0.21, 0.5, 0.30, 0.5, 0.19, 0.52, 0.50, 0.9, 0.1, 0.0;
  const std::vector<Eigen::MatrixXd> segs = {seg};
  RawRuleBuildSummary sum;
  auto set = RawRuleSet::BuildFromScaled(spec, segs, &sum);
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(sum.windows, 4);
  // Cells: (2,5) holds windows 1 and 3; (3,5) window 2; (5,9) window 4.
  ASSERT_EQ(set->size(), 3);
  EXPECT_EQ(set->counts()[0], 2u);
  EXPECT_NEAR(set->antecedent(0)[0], 0.2, 1e-15);
  EXPECT_NEAR(set->antecedent(0)[1], 0.5, 1e-15);
  EXPECT_NEAR(set->consequent(0)[0], 0.40, 1e-15);
  EXPECT_NEAR(set->spreads()[0], 0.10, 1e-15);  // population std of {0.30, 0.50}
  EXPECT_EQ(set->counts()[1], 1u);
  EXPECT_EQ(set->spreads()[1], 0.0);
  // β defaults to q when quantized and unset.
  spec.rules.beta.reset();
  auto q_beta = RawRuleSet::BuildFromScaled(spec, segs);
  ASSERT_TRUE(q_beta.ok());
  EXPECT_EQ(q_beta->params().beta[0], 0.1);
}

TEST(RawRuleSet, BetaIsDerivedFromTheDataWhenNeitherBetaNorQIsGiven) {
  ModelSpec spec = Spec(1, 1, 1, 1);
  spec.rules.beta.reset();
  const std::vector<Eigen::MatrixXd> segs = {FirstOrder(500, 0.3, 1)};
  RawRuleBuildSummary sum;
  auto set = RawRuleSet::BuildFromScaled(spec, segs, &sum);
  ASSERT_TRUE(set.ok());
  EXPECT_GT(sum.beta, 0.0);
  EXPECT_LT(sum.beta, 0.5);
  EXPECT_EQ(set->params().beta[3], sum.beta);
}

// Build stores rules in the k-d tree's leaf order: every antecedent must keep its own consequent,
// count and spread through that permutation.
TEST(RawRuleSet, LeafOrderKeepsEachRuleIntact) {
  ModelSpec spec = Spec(1, 1, 0, 0);
  const std::vector<Eigen::MatrixXd> segs = {FirstOrder(5000, 0.4, 4)};
  auto set = RawRuleSet::BuildFromScaled(spec, segs);
  ASSERT_TRUE(set.ok());
  ASSERT_EQ(set->size(), 4999);
  for (int64_t j = 0; j < set->size(); ++j) {
    const std::span<const double> a = set->antecedent(j);
    ASSERT_NEAR(set->consequent(j)[0], 0.8 * a[0] + 0.2 * a[1], 1e-15) << j;
  }
  spec.rules.quantization_step = 0.05;
  auto merged = RawRuleSet::BuildFromScaled(spec, segs);
  ASSERT_TRUE(merged.ok());
  uint64_t total = 0;
  for (uint32_t c : merged->counts()) total += c;
  EXPECT_EQ(total, 4999u);
  // A rule of one window has zero spread; merged rules spread at most a cell's worth.
  for (int64_t j = 0; j < merged->size(); ++j) {
    if (merged->counts()[static_cast<size_t>(j)] == 1) {
      EXPECT_EQ(merged->spreads()[static_cast<size_t>(j)], 0.0);
    }
    EXPECT_LE(merged->spreads()[static_cast<size_t>(j)], 0.05);
  }
}

TEST(RawRuleSet, BuildFromEngineeringUnitsScalesAndIgnoresDisturbances) {
  ModelSpec spec = Spec(1, 1, 0, 0);
  spec.output_ranges = {{400.0, 440.0}};
  spec.input_ranges = {{0.0, 10.0}};
  spec.disturbance_tags = {"d"};
  spec.disturbance_ranges = {{0.0, 1.0}};
  AlignedSegment seg;
  seg.ts_us = spec.ts_us;
  seg.values.resize(2, 3);
  seg.values << 410.0, 5.0, 123.0, 420.0, 2.0, -9.0;
  const std::vector<AlignedSegment> segs = {seg};
  auto set = RawRuleSet::Build(spec, segs);
  ASSERT_TRUE(set.ok()) << set.status();
  ASSERT_EQ(set->size(), 1);
  EXPECT_DOUBLE_EQ(set->antecedent(0)[0], 0.25);
  EXPECT_DOUBLE_EQ(set->antecedent(0)[1], 0.5);
  EXPECT_DOUBLE_EQ(set->consequent(0)[0], 0.5);
}

TEST(RawRuleSet, BadInputIsAClearStatus) {
  const ModelSpec spec = Spec(1, 1, 1, 1);
  auto code_of = [&](const std::vector<Eigen::MatrixXd>& segs) {
    return RawRuleSet::BuildFromScaled(spec, segs).status();
  };
  EXPECT_EQ(code_of({}).code(), absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXd one_col = Eigen::MatrixXd::Zero(10, 1);
  const absl::Status cols = code_of({one_col});
  EXPECT_EQ(cols.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(cols.message().find("segments[0]"), absl::string_view::npos);
  Eigen::MatrixXd nan = FirstOrder(10, 0.1, 2);
  nan(4, 1) = std::numeric_limits<double>::quiet_NaN();
  const absl::Status st = code_of({FirstOrder(10, 0.1, 3), nan});
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("segments[1] row 4 column 1"), absl::string_view::npos) << st;
  Eigen::MatrixXd inf = FirstOrder(10, 0.1, 2);
  inf(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(code_of({inf}).code(), absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXd huge = FirstOrder(10, 0.1, 2);
  huge(2, 0) = 1e9;  // a wrong engineering range
  EXPECT_NE(code_of({huge}).message().find("engineering range"), absl::string_view::npos);
  // Orders longer than the data.
  const absl::Status short_data = code_of({FirstOrder(2, 0.1, 2), FirstOrder(1, 0.1, 3)});
  EXPECT_EQ(short_data.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(short_data.message().find("longest segment has 2"), absl::string_view::npos);
  // An invalid spec (zero range) is reported before any data is looked at.
  ModelSpec zero = spec;
  zero.input_ranges[0] = {1.0, 1.0};
  EXPECT_EQ(RawRuleSet::BuildFromScaled(zero, std::vector<Eigen::MatrixXd>{FirstOrder(9, 0, 1)})
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  // Engineering-unit build: wrong column count and non-finite value name the tag.
  AlignedSegment seg;
  seg.values = Eigen::MatrixXd::Zero(5, 3);
  EXPECT_EQ(RawRuleSet::Build(spec, std::vector<AlignedSegment>{seg}).status().code(),
            absl::StatusCode::kInvalidArgument);
  seg.values = Eigen::MatrixXd::Zero(5, 2);
  seg.values(3, 1) = std::numeric_limits<double>::quiet_NaN();
  const absl::Status eng = RawRuleSet::Build(spec, std::vector<AlignedSegment>{seg}).status();
  EXPECT_NE(eng.message().find("(u0)"), absl::string_view::npos) << eng;
}

TEST(RawRuleSet, FromRulesValidatesSizesAndValues) {
  const ModelSpec spec = Spec(1, 1, 0, 0);
  EXPECT_TRUE(RawRuleSet::FromRules(spec, {0.1, 0.2}, {0.3}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {}, {}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {0.1, 0.2, 0.3}, {0.3}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {0.1, 0.2}, {0.3, 0.4}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {0.1, std::nan("")}, {0.3}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {0.1, 0.2}, {0.3}, {0}).ok());
  EXPECT_FALSE(RawRuleSet::FromRules(spec, {0.1, 0.2}, {0.3}, {1}, {-1.0}).ok());
}

// ---------------------------------------------------------------------------------------------
// Fuzzy prediction, eq. 8–9.

TEST(FuzzyMembership, TrapezoidHasAFlatTopAndALinearFlank) {
  EXPECT_EQ(TrapezoidMembership(0.5, 0.5, 0.1, 0.2), 1.0);
  EXPECT_EQ(TrapezoidMembership(0.6, 0.5, 0.1, 0.2), 1.0);
  EXPECT_NEAR(TrapezoidMembership(0.7, 0.5, 0.1, 0.2), 0.5, 1e-12);
  EXPECT_NEAR(TrapezoidMembership(0.3, 0.5, 0.1, 0.2), 0.5, 1e-12);
  EXPECT_EQ(TrapezoidMembership(0.8, 0.5, 0.1, 0.2), 0.0);
  EXPECT_EQ(TrapezoidMembership(0.61, 0.5, 0.1, 0.0), 0.0);  // β = 0: a crisp box ...
  EXPECT_EQ(TrapezoidMembership(0.55, 0.5, 0.1, 0.0), 1.0);
  EXPECT_EQ(TrapezoidMembership(0.5, 0.25, 0.25, 0.0), 0.0);  // ... open, like the index's
}

TEST(FuzzyMembership, TNormsCombineElementMemberships) {
  FuzzyParams p;
  p.alpha = {0.0, 0.0};
  p.beta = {1.0, 1.0};
  const double a[2] = {0.0, 0.0};
  const double z[2] = {0.5, 0.2};  // μ = 0.5 and 0.8
  p.t_norm = TNorm::kMin;
  EXPECT_NEAR(RuleMembership(z, a, p), 0.5, 1e-15);
  p.t_norm = TNorm::kProduct;
  EXPECT_NEAR(RuleMembership(z, a, p), 0.4, 1e-15);
  p.t_norm = TNorm::kSoftMin;
  p.softmin_sharpness = 20.0;
  const double expected = std::pow(0.5 * (std::pow(0.5, -20.0) + std::pow(0.8, -20.0)), -0.05);
  EXPECT_NEAR(RuleMembership(z, a, p), expected, 1e-12);
  EXPECT_GE(RuleMembership(z, a, p), 0.5);
  EXPECT_LE(RuleMembership(z, a, p), 0.5 * std::pow(2.0, 0.05) + 1e-12);
  // Soft-min is 1 in the core and 0 outside the support, like min.
  const double centre[2] = {0.0, 0.0};
  EXPECT_EQ(RuleMembership(centre, a, p), 1.0);
  const double outside[2] = {1.5, 0.0};
  EXPECT_EQ(RuleMembership(outside, a, p), 0.0);
  p.softmin_sharpness = 1000.0;
  EXPECT_NEAR(RuleMembership(z, a, p), 0.5, 1e-3);  // tends to min
}

TEST(FuzzyPrediction, WeightedMeanOfFiringRules) {
  ModelSpec spec = Spec(1, 1, 0, 0);
  spec.rules.alpha = 0.0;
  spec.rules.beta = 0.4;
  spec.rules.t_norm = TNorm::kMin;
  // Rules at (0.2, 0.5) → 1.0 and (0.4, 0.5) → 3.0; a far rule at (0.9, 0.9) → 7.
  auto set = RawRuleSet::FromRules(spec, {0.2, 0.5, 0.4, 0.5, 0.9, 0.9}, {1.0, 3.0, 7.0});
  ASSERT_TRUE(set.ok());
  const std::vector<double> z = {0.25, 0.5};  // μ = 0.875 and 0.625
  std::vector<double> y(1);
  FuzzyStepInfo info;
  ASSERT_TRUE(set->Predict(z, y, &info).ok());
  EXPECT_NEAR(y[0], (0.875 * 1.0 + 0.625 * 3.0) / 1.5, 1e-12);
  EXPECT_EQ(info.fired, 2);
  EXPECT_EQ(info.candidates, 2);
  EXPECT_NEAR(info.total_membership, 1.5, 1e-12);
  EXPECT_EQ(info.coverage, 1.0);
  EXPECT_FALSE(info.extrapolated);
}

TEST(FuzzyPrediction, NoFiringRuleFallsBackToTheNearestInMaxNorm) {
  ModelSpec spec = Spec(1, 1, 0, 0);
  spec.rules.beta = 0.05;
  // In L2 rule 0 is nearer to (0.5, 0.5); in the max-norm rule 1 is (0.3 vs 0.35).
  auto set = RawRuleSet::FromRules(spec, {0.5, 0.85, 0.2, 0.2, 0.95, 0.95}, {1.0, 2.0, 3.0});
  ASSERT_TRUE(set.ok());
  const std::vector<double> z = {0.5, 0.5};
  std::vector<double> y(1);
  FuzzyStepInfo info;
  ASSERT_TRUE(set->Predict(z, y, &info).ok());
  EXPECT_TRUE(info.extrapolated);
  EXPECT_EQ(info.coverage, 0.0);
  EXPECT_EQ(info.nearest_rule, 1);
  EXPECT_NEAR(info.nearest_distance, 0.3, 1e-15);
  EXPECT_EQ(y[0], 2.0);
  ASSERT_TRUE(set->Predict(z, y, &info, RuleSearch::kLinearScan).ok());
  EXPECT_EQ(info.nearest_rule, 1);
}

TEST(FuzzyPrediction, IndexAndLinearScanGiveBitIdenticalAnswers) {
  ModelSpec spec = Spec(1, 1, 3, 3);
  spec.rules.alpha = 0.02;
  spec.rules.beta = 0.08;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 20000, dim = spec.antecedent_dim();
  std::vector<double> ante(static_cast<size_t>(n * dim)), cons(static_cast<size_t>(n));
  for (double& v : ante) v = u(rng);
  for (double& v : cons) v = u(rng);
  for (TNorm t : {TNorm::kMin, TNorm::kProduct, TNorm::kSoftMin}) {
    spec.rules.t_norm = t;
    auto set = RawRuleSet::FromRules(spec, ante, cons);
    ASSERT_TRUE(set.ok());
    int extrapolated = 0, fired = 0;
    for (int q = 0; q < 300; ++q) {
      std::vector<double> z(static_cast<size_t>(dim));
      // Half the queries sit on a rule (many fire), half are random (often nothing fires).
      for (int i = 0; i < dim; ++i) {
        z[static_cast<size_t>(i)] =
            q % 2 == 0 ? ante[static_cast<size_t>((q * 37 % n) * dim + i)] + 0.03 * (u(rng) - 0.5)
                       : u(rng);
      }
      std::vector<double> y1(1), y2(1);
      FuzzyStepInfo i1, i2;
      ASSERT_TRUE(set->Predict(z, y1, &i1, RuleSearch::kIndex).ok());
      ASSERT_TRUE(set->Predict(z, y2, &i2, RuleSearch::kLinearScan).ok());
      EXPECT_EQ(std::bit_cast<uint64_t>(y1[0]), std::bit_cast<uint64_t>(y2[0])) << "query " << q;
      EXPECT_EQ(i1.candidates, i2.candidates);
      EXPECT_EQ(i1.fired, i2.fired);
      EXPECT_EQ(i1.nearest_rule, i2.nearest_rule);
      extrapolated += i1.extrapolated ? 1 : 0;
      fired += i1.fired > 0 ? 1 : 0;
    }
    EXPECT_GT(extrapolated, 10);  // both paths were exercised
    EXPECT_GT(fired, 100);
  }
}

TEST(FuzzyPrediction, PredictRejectsWrongSizesAndNonFiniteQueries) {
  auto set = RawRuleSet::FromRules(Spec(1, 1, 0, 0), {0.1, 0.2}, {0.3});
  ASSERT_TRUE(set.ok());
  std::vector<double> y(1), bad_y(2);
  EXPECT_EQ(set->Predict(std::vector<double>{0.1}, y, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(set->Predict(std::vector<double>{0.1, 0.2}, bad_y, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  const absl::Status nan = set->Predict(std::vector<double>{0.1, std::nan("")}, y, nullptr);
  EXPECT_NE(nan.message().find("query[1]"), absl::string_view::npos);
  EXPECT_EQ(RawRuleSet().Predict(std::vector<double>{0.1, 0.2}, y, nullptr).code(),
            absl::StatusCode::kFailedPrecondition);
}

// The gradient of ŷ with respect to the query, through Jets, matches central differences where
// the trapezoids are smooth.
TEST(FuzzyPrediction, JetGradientMatchesCentralDifferences) {
  ModelSpec spec = Spec(1, 1, 1, 1);
  spec.rules.alpha = 0.01;
  spec.rules.beta = 0.3;
  const std::vector<Eigen::MatrixXd> segs = {FirstOrder(400, 0.2, 5)};
  for (TNorm t : {TNorm::kProduct, TNorm::kSoftMin}) {
    spec.rules.t_norm = t;
    auto set = RawRuleSet::BuildFromScaled(spec, segs);
    ASSERT_TRUE(set.ok());
    const std::vector<double> z0 = {0.43, 0.41, 0.52, 0.47};
    using J = Jet<>;
    std::vector<J> zj(4);
    for (int i = 0; i < 4; ++i)
      zj[static_cast<size_t>(i)] = J::Variable(z0[static_cast<size_t>(i)], i, 4);
    J yj;
    const FuzzyStepInfo info = set->PredictStep(zj.data(), &yj);
    ASSERT_GT(info.fired, 3);
    for (int i = 0; i < 4; ++i) {
      const double h = 1e-6;
      std::vector<double> zp = z0, zm = z0;
      zp[static_cast<size_t>(i)] += h;
      zm[static_cast<size_t>(i)] -= h;
      double yp = 0, ym = 0;
      set->PredictStep(zp.data(), &yp);
      set->PredictStep(zm.data(), &ym);
      const double fd = (yp - ym) / (2 * h);
      EXPECT_NEAR(yj.v[i], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "element " << i;
    }
    double y = 0;
    set->PredictStep(z0.data(), &y);
    // Jet division is x·(1/y): the value may differ from the double path in the last bit.
    EXPECT_NEAR(yj.a, y, 1e-14);
  }
}

// Copies share the rules and index; concurrent predictions must agree with serial ones.
TEST(FuzzyPrediction, ConcurrentPredictionsOnSharedCopiesAgreeWithSerial) {
  ModelSpec spec = Spec(1, 1, 2, 2);
  spec.rules.beta = 0.05;
  auto built =
      RawRuleSet::BuildFromScaled(spec, std::vector<Eigen::MatrixXd>{FirstOrder(4000, 0.3, 6)});
  ASSERT_TRUE(built.ok());
  const RawRuleSet set = *built;
  const RawRuleSet copy = set;  // shares the data
  EXPECT_EQ(copy.antecedents().data(), set.antecedents().data());
  std::vector<double> serial(400);
  for (int q = 0; q < 400; ++q) {
    set.PredictStep(set.antecedent(q * 9).data(), &serial[static_cast<size_t>(q)]);
  }
  std::vector<double> a(400), b(400);
  std::thread t1([&] {
    for (int q = 0; q < 400; ++q)
      set.PredictStep(set.antecedent(q * 9).data(), &a[static_cast<size_t>(q)]);
  });
  std::thread t2([&] {
    for (int q = 0; q < 400; ++q)
      copy.PredictStep(copy.antecedent(q * 9).data(), &b[static_cast<size_t>(q)]);
  });
  t1.join();
  t2.join();
  EXPECT_EQ(a, serial);
  EXPECT_EQ(b, serial);
}

// ---------------------------------------------------------------------------------------------
// Blobs.

TEST(RawRuleSetBlob, RoundTripIsBitExactAndPredictsIdentically) {
  ModelSpec spec = Spec(1, 1, 2, 2);
  spec.output_ranges = {{400.0, 440.0}};
  spec.disturbance_tags = {"Ai"};
  spec.disturbance_ranges = {{0.9, 1.1}};
  spec.rules.beta.reset();  // derived β must survive the round trip
  spec.rules.t_norm = TNorm::kSoftMin;
  const std::vector<Eigen::MatrixXd> segs = {FirstOrder(300, 0.2, 8), FirstOrder(100, 0.9, 9)};
  auto set = RawRuleSet::BuildFromScaled(spec, segs);
  ASSERT_TRUE(set.ok());
  const std::string blob = set->EncodeBlob();
  auto back = RawRuleSet::DecodeBlob(blob);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->size(), set->size());
  ExpectBitEqual(back->antecedents(), set->antecedents());
  ExpectBitEqual(back->consequents(), set->consequents());
  ExpectBitEqual(back->spreads(), set->spreads());
  ExpectBitEqual(back->params().beta, set->params().beta);
  EXPECT_TRUE(std::equal(back->counts().begin(), back->counts().end(), set->counts().begin()));
  EXPECT_EQ(back->spec().AllTags(), set->spec().AllTags());
  EXPECT_EQ(back->spec().output_ranges[0].hi, 440.0);
  EXPECT_FALSE(back->spec().rules.beta.has_value());
  EXPECT_EQ(back->spec().rules.t_norm, TNorm::kSoftMin);
  EXPECT_EQ(back->EncodeBlob(), blob);
  for (int q = 0; q < 50; ++q) {
    const std::span<const double> z = set->antecedent(q * 7);
    std::vector<double> y1(1), y2(1);
    ASSERT_TRUE(set->Predict(z, y1, nullptr).ok());
    ASSERT_TRUE(back->Predict(z, y2, nullptr).ok());
    EXPECT_EQ(std::bit_cast<uint64_t>(y1[0]), std::bit_cast<uint64_t>(y2[0]));
  }
}

TEST(RawRuleSetBlob, CorruptBlobsAreRejected) {
  auto set = RawRuleSet::FromRules(Spec(1, 1, 0, 0), {0.1, 0.2, 0.3, 0.4}, {0.3, 0.5});
  ASSERT_TRUE(set.ok());
  const std::string blob = set->EncodeBlob();
  for (size_t len = 0; len < blob.size(); len += 7) {
    EXPECT_FALSE(RawRuleSet::DecodeBlob(blob.substr(0, len)).ok()) << len;
  }
  std::string flipped = blob;
  flipped[blob.size() / 2] = static_cast<char>(flipped[blob.size() / 2] ^ 1);
  EXPECT_EQ(RawRuleSet::DecodeBlob(flipped).status().code(), absl::StatusCode::kDataLoss);
  std::string magic = blob;
  magic[0] = 'X';
  EXPECT_EQ(RawRuleSet::DecodeBlob(magic).status().code(), absl::StatusCode::kInvalidArgument);
  // A well-formed blob of the right kind whose contents are inconsistent (dim mismatch).
  BlobWriter w(RawRuleSet::kBlobMagic, RawRuleSet::kBlobVersion);
  EncodeModelSpec(set->spec(), &w);
  w.PutU32(99);
  w.PutU32(1);
  EXPECT_EQ(RawRuleSet::DecodeBlob(w.Finish()).status().code(), absl::StatusCode::kDataLoss);
  // A newer format version is refused as such.
  BlobWriter v2(RawRuleSet::kBlobMagic, RawRuleSet::kBlobVersion + 1);
  EXPECT_EQ(RawRuleSet::DecodeBlob(v2.Finish()).status().code(), absl::StatusCode::kUnimplemented);
}

TEST(RawRuleSet, MemoryGrowsWithTheRules) {
  const ModelSpec spec = Spec(1, 1, 3, 3);
  auto small =
      RawRuleSet::BuildFromScaled(spec, std::vector<Eigen::MatrixXd>{FirstOrder(100, 0.1, 1)});
  auto large =
      RawRuleSet::BuildFromScaled(spec, std::vector<Eigen::MatrixXd>{FirstOrder(10000, 0.1, 1)});
  ASSERT_TRUE(small.ok() && large.ok());
  // At least the antecedents and consequents: 9 doubles per rule.
  EXPECT_GE(large->MemoryBytes(), static_cast<size_t>(large->size()) * 9 * sizeof(double));
  EXPECT_GT(large->MemoryBytes(), 50 * small->MemoryBytes());
}

}  // namespace
}  // namespace fmpc
