#include "core/fractal/fractal_reducer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/rules/binary_io.h"
#include "testing/cstr_test_plant.h"

namespace fmpc {
namespace {

// Sine of the angle between two vectors (the similarity of eq. 10).
double Sine(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const double c = a.dot(b) / (a.norm() * b.norm());
  return std::sqrt(std::max(0.0, 1.0 - c * c));
}

// Representatives of S as (group key, vector) — the identity of a rule set for comparisons.
struct Rep {
  std::vector<int64_t> key;
  Eigen::VectorXd x;
  bool quiescent;
};
std::vector<Rep> Reps(const FractalRuleSet& s) {
  std::vector<Rep> reps;
  for (int i = 0; i < s.size(); ++i) {
    const int g = s.group[static_cast<size_t>(i)];
    std::vector<int64_t> key(s.group_keys.begin() + g * s.group_key_size,
                             s.group_keys.begin() + (g + 1) * s.group_key_size);
    reps.push_back({key, s.x.col(i), s.quiescent[static_cast<size_t>(i)] != 0});
  }
  return reps;
}

// True when every representative of a has one of b with the same key within sine eps.
bool Covered(const FractalRuleSet& a, const FractalRuleSet& b, double eps) {
  const int cmp =
      a.options.mode == SimilarityMode::kOutputs ? a.layout.ny + a.layout.h_size() : a.layout.dim();
  for (const Rep& ra : Reps(a)) {
    if (ra.quiescent) continue;
    bool found = false;
    for (const Rep& rb : Reps(b)) {
      if (rb.quiescent || rb.key != ra.key) continue;
      if (Sine(ra.x.head(cmp), rb.x.head(cmp)) <= eps) {
        found = true;
        break;
      }
    }
    if (!found) return false;
  }
  return true;
}

IncrementalRules CstrRules(int samples, double a_i, uint64_t seed) {
  testing::AprbsOptions o;
  o.seed = seed;
  const testing::CstrRun run =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(samples, o), a_i));
  auto rules = ExtractIncrementalRules({ScaledSegment{run.y, run.u}}, IncrementalLayout{});
  EXPECT_TRUE(rules.ok()) << rules.status();
  return *rules;
}

// Property 1: y_{k+1} = α y_k (input held) reduces to one rule, plus quiescent rules.
TEST(FractalProperty, LinearFirstOrderReducesToOneRule) {
  for (SimilarityMode mode : {SimilarityMode::kJoint, SimilarityMode::kOutputs}) {
    std::vector<ScaledSegment> segments;
    for (double y0 : {1.0, 0.3, -0.7, 2.5}) {  // several initial conditions, both signs
      ScaledSegment seg;
      seg.y.resize(150, 1);
      seg.u = Eigen::MatrixXd::Constant(150, 1, 0.4);
      double y = y0;
      for (int k = 0; k < 150; ++k, y *= 0.9) seg.y(k, 0) = y;
      segments.push_back(seg);
    }
    auto rules = ExtractIncrementalRules(segments, IncrementalLayout{1, 1, 3, 3});
    ASSERT_TRUE(rules.ok());
    FractalOptions o;
    o.mode = mode;
    o.epsilon = 1e-6;
    o.eta = 1e-4;
    ReductionSummary summary;
    auto s = ReduceRules(*rules, o, &summary);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_EQ(summary.rules_in, rules->size());
    EXPECT_EQ(s->size() - summary.quiescent_representatives, 1) << summary.message;
    EXPECT_GT(summary.quiescent_rules, 0);  // the tails decay below η
    EXPECT_EQ(s->rules_represented(), rules->size());
    // Only positive scales allowed: the two signs of y0 give two rules.
    o.positive_scale_only = true;
    auto sp = ReduceRules(*rules, o, &summary);
    ASSERT_TRUE(sp.ok());
    EXPECT_EQ(sp->size() - summary.quiescent_representatives, 2);
  }
}

// A plant whose disturbance d only rescales its increments, and whose next increment is, for a
// fixed control pattern, homogeneous in the past increments (the premise of the paper's outputs
// mode): Δy_{k+1} = (1.1 + 0.5 tanh(3 Δu_k) + 0.2 Δu_{k−1}²) Δy_k − 0.4 Δy_{k−1}, started
// from increments of size d. The same inputs and initial conditions then give Δy(d) = d·Δy(1).
// Segments: many short runs from different initial conditions, as in the paper's §3.1.
std::vector<ScaledSegment> IncrementScaledPlant(double d, int runs, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> init(-1.0, 1.0);
  std::uniform_int_distribution<int> level(0, 1);
  std::vector<ScaledSegment> segs;
  for (int r = 0; r < runs; ++r) {
    ScaledSegment seg;
    const int t = 40;
    seg.y.resize(t, 1);
    seg.u.resize(t, 1);
    for (int k = 0; k < t; ++k) seg.u(k, 0) = 0.3 * level(rng);
    seg.y(0, 0) = 0.5;
    seg.y(1, 0) = 0.5 + 0.02 * d * init(rng);
    seg.y(2, 0) = seg.y(1, 0) + 0.02 * d * init(rng);
    for (int k = 2; k + 1 < t; ++k) {
      const double dy1 = seg.y(k, 0) - seg.y(k - 1, 0), dy2 = seg.y(k - 1, 0) - seg.y(k - 2, 0);
      const double du1 = seg.u(k, 0) - seg.u(k - 1, 0), du2 = seg.u(k - 1, 0) - seg.u(k - 2, 0);
      seg.y(k + 1, 0) =
          seg.y(k, 0) + (1.1 + 0.5 * std::tanh(3 * du1) + 0.2 * du2 * du2) * dy1 - 0.4 * dy2;
    }
    segs.push_back(seg);
  }
  return segs;
}

// Property 2 (eq. 16–18).
TEST(FractalProperty, DisturbanceEquivalence) {
  const IncrementalLayout layout{1, 1, 3, 3};
  const double d1 = 1.0, d2 = 1.3;
  auto r1 = ExtractIncrementalRules(IncrementScaledPlant(d1, 200, 11), layout);
  auto r2 = ExtractIncrementalRules(IncrementScaledPlant(d2, 200, 11), layout);
  ASSERT_TRUE(r1.ok() && r2.ok());
  IncrementalRules both = *r1;
  ASSERT_TRUE(both.Append(*r2).ok());
  FractalOptions o;
  o.mode = SimilarityMode::kOutputs;
  o.epsilon = 0.02;
  // No noise floor: a floor in absolute units would call a rule quiescent at d1 and not at d2.
  o.eta = 0.0;
  o.control_quantum = 0.05;
  auto s1 = ReduceRules(*r1, o), s2 = ReduceRules(*r2, o), s12 = ReduceRules(both, o);
  ASSERT_TRUE(s1.ok() && s2.ok() && s12.ok());
  EXPECT_LT(s1->size(), r1->size() / 2);  // it really reduces
  // eq. 16: τ(R(d1)) = τ(R(d2)) up to ε; eq. 17: = τ(R(d1) ∪ R(d2)). Rounding may move a rule
  // across a cone boundary, hence "up to ε": the sizes agree within 1 %, and every
  // representative of one set has a counterpart within ε in the other.
  EXPECT_NEAR(s1->size(), s2->size(), 0.01 * s1->size());
  EXPECT_NEAR(s1->size(), s12->size(), 0.01 * s1->size());
  EXPECT_TRUE(Covered(*s1, *s2, o.epsilon) && Covered(*s2, *s1, o.epsilon));
  EXPECT_TRUE(Covered(*s1, *s12, o.epsilon) && Covered(*s12, *s1, o.epsilon));
  // eq. 18: χ(S) built at d1 alone predicts fresh runs of the plant at d1 and at d2.
  ChiOptions co;
  co.variant = ChiVariant::kLocalLinear;
  auto chi = FractalChi::Create(*s1, co);
  ASSERT_TRUE(chi.ok()) << chi.status();
  for (double d : {d1, d2}) {
    double err2 = 0.0, inc2 = 0.0;
    for (const ScaledSegment& seg : IncrementScaledPlant(d, 40, 12)) {
      for (int k = 3; k + 1 < seg.y.rows(); ++k) {
        double h[3], c[3], ul = seg.u(k, 0), o1 = 0.0;
        for (int j = 0; j < 3; ++j) {
          h[j] = seg.y(k - j, 0) - seg.y(k - j - 1, 0);
          c[j] = seg.u(k - j, 0) - seg.u(k - j - 1, 0);
        }
        chi->Increment(h, c, &ul, &o1);
        const double dy = seg.y(k + 1, 0) - seg.y(k, 0);
        err2 += (o1 - dy) * (o1 - dy);
        inc2 += dy * dy;
      }
    }
    // One-step error a small fraction of the increments themselves.
    EXPECT_LT(std::sqrt(err2 / inc2), 0.02) << "d = " << d;
  }
}

TEST(Fractal, OrderIndependent) {
  const IncrementalRules rules = CstrRules(3000, 1.0, 5);
  std::vector<int> perm(static_cast<size_t>(rules.size()));
  for (size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<int>(i);
  std::mt19937 rng(17);
  std::shuffle(perm.begin(), perm.end(), rng);
  IncrementalRules shuffled = rules;
  for (int i = 0; i < rules.size(); ++i) {
    shuffled.x.col(i) = rules.x.col(perm[static_cast<size_t>(i)]);
    shuffled.u_level.col(i) = rules.u_level.col(perm[static_cast<size_t>(i)]);
    shuffled.y_level.col(i) = rules.y_level.col(perm[static_cast<size_t>(i)]);
  }
  for (SimilarityMode mode : {SimilarityMode::kJoint, SimilarityMode::kOutputs}) {
    FractalOptions o;
    o.mode = mode;
    o.context_band = mode == SimilarityMode::kJoint ? 0.1 : 0.0;
    auto a = ReduceRules(rules, o), b = ReduceRules(shuffled, o);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_LT(a->size(), rules.size());
    EXPECT_EQ(EncodeFractalRuleSet(*a), EncodeFractalRuleSet(*b));  // bit for bit
  }
}

TEST(Fractal, Idempotent) {
  const IncrementalRules rules = CstrRules(3000, 1.0, 6);
  for (SimilarityMode mode : {SimilarityMode::kJoint, SimilarityMode::kOutputs}) {
    FractalOptions o;
    o.mode = mode;
    auto s = ReduceRules(rules, o);
    ASSERT_TRUE(s.ok());
    auto ss = ReduceRules(s->AsRules(), o);
    ASSERT_TRUE(ss.ok());
    EXPECT_EQ(ss->size(), s->size());
    EXPECT_EQ(ss->x, s->x);
    for (int64_t c : ss->count) EXPECT_EQ(c, 1);  // nothing left to absorb
  }
}

TEST(Fractal, RepresentativeIsLargerNormAndScalesAreBounded) {
  const IncrementalRules rules = CstrRules(2000, 1.0, 7);
  FractalOptions o;
  auto s = ReduceRules(rules, o);
  ASSERT_TRUE(s.ok());
  for (double m : s->scales) {
    EXPECT_LE(std::abs(m), 1.0 + 1e-12);
    EXPECT_GT(std::abs(m), 0.0);
  }
  EXPECT_EQ(
      static_cast<int64_t>(s->scales.size()) + s->size() -
          std::count(s->quiescent.begin(), s->quiescent.end(), 1),
      s->rules_represented() - [&] {
        int64_t q = 0;
        for (int i = 0; i < s->size(); ++i)
          if (s->quiescent[static_cast<size_t>(i)]) q += s->count[static_cast<size_t>(i)];
        return q;
      }());
}

TEST(Fractal, DroppingScalesKeepsRepresentativesAndReportsDimension) {
  const IncrementalRules rules = CstrRules(2000, 1.0, 10);
  FractalOptions o;
  ReductionSummary with, without;
  auto a = ReduceRules(rules, o, &with);
  o.keep_scales = false;
  auto b = ReduceRules(rules, o, &without);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->x, b->x);
  EXPECT_EQ(a->count, b->count);
  EXPECT_TRUE(b->scales.empty());
  EXPECT_LT(b->bytes(), a->bytes());
  EXPECT_TRUE(std::isnan(with.dimension));
  EXPECT_DOUBLE_EQ(without.dimension, DimensionFromScales(a->scales).dimension);
  EXPECT_TRUE(DecodeFractalRuleSet(EncodeFractalRuleSet(*b)).ok());
}

TEST(Fractal, BlobRoundTripIsBitExact) {
  const IncrementalRules rules = CstrRules(1500, 1.0, 8);
  FractalOptions o;
  o.mode = SimilarityMode::kOutputs;
  o.context_band = 0.2;
  auto s = ReduceRules(rules, o);
  ASSERT_TRUE(s.ok());
  const std::string blob = EncodeFractalRuleSet(*s);
  auto back = DecodeFractalRuleSet(blob);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(EncodeFractalRuleSet(*back), blob);
  EXPECT_EQ(back->x, s->x);
  EXPECT_EQ(back->scales, s->scales);
  EXPECT_EQ(back->group_keys, s->group_keys);
  EXPECT_LT(s->bytes(), rules.bytes());
  // Corruption is a Status, never a crash.
  std::string bad = blob;
  bad[bad.size() / 2] ^= 0x5a;
  EXPECT_FALSE(DecodeFractalRuleSet(bad).ok());
  EXPECT_FALSE(DecodeFractalRuleSet(blob.substr(0, blob.size() - 9)).ok());
  EXPECT_FALSE(DecodeFractalRuleSet("").ok());
  EXPECT_FALSE(DecodeFractalRuleSet("not a blob at all").ok());
}

TEST(Fractal, BadInputIsInvalidArgument) {
  const IncrementalRules rules = CstrRules(200, 1.0, 9);
  FractalOptions o;
  for (double eps : {0.0, -0.1, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    o.epsilon = eps;
    auto s = ReduceRules(rules, o);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << eps;
    EXPECT_NE(s.status().message().find("epsilon"), std::string::npos);
  }
  o = FractalOptions{};
  o.eta = -1.0;
  EXPECT_EQ(ReduceRules(rules, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = FractalOptions{};
  o.mode = SimilarityMode::kOutputs;
  o.control_quantum = 0.0;
  EXPECT_EQ(ReduceRules(rules, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = FractalOptions{};
  IncrementalRules empty;
  EXPECT_EQ(ReduceRules(empty, o).status().code(), absl::StatusCode::kInvalidArgument);
  IncrementalRules nan = rules;
  nan.x(2, 5) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(ReduceRules(nan, o).status().code(), absl::StatusCode::kInvalidArgument);
  IncrementalRules wrong = rules;
  wrong.layout.n = 2;
  EXPECT_EQ(ReduceRules(wrong, o).status().code(), absl::StatusCode::kInvalidArgument);
  IncrementalRules short_levels = rules;
  short_levels.u_level.resize(1, 3);
  EXPECT_EQ(ReduceRules(short_levels, o).status().code(), absl::StatusCode::kInvalidArgument);
}

// Fig. 6: |S| saturates as |R| grows for one control pattern.
TEST(Fractal, SizeSaturatesForOneControlPattern) {
  // Same moves (a +2 K step after rest) from many initial conditions of the CSTR.
  auto rules_for = [](int runs) {
    std::vector<ScaledSegment> segs;
    std::mt19937_64 rng(21);
    std::uniform_real_distribution<double> level(405.0, 432.0);
    for (int r = 0; r < runs; ++r) {
      testing::CstrTestPlant plant(1.0);
      plant.SettleAt(level(rng));
      const double u0 = level(rng);  // a new level: the transient is the "initial condition"
      std::vector<double> u(30, u0);
      testing::CstrRun run;
      run.y.resize(30, 1);
      run.u.resize(30, 1);
      for (int k = 0; k < 30; ++k) {
        run.y(k, 0) = plant.output();
        run.u(k, 0) = u[static_cast<size_t>(k)];
        plant.Step(u[static_cast<size_t>(k)]);
      }
      const testing::CstrRun s = testing::ScaleCstrRun(run);
      segs.push_back(ScaledSegment{s.y, s.u});
    }
    return *ExtractIncrementalRules(segs, IncrementalLayout{});
  };
  FractalOptions o;
  o.mode = SimilarityMode::kOutputs;
  o.eta = 1e-5;
  auto small = ReduceRules(rules_for(100), o), large = ReduceRules(rules_for(800), o);
  ASSERT_TRUE(small.ok() && large.ok());
  // 8× the rules, far less than 8× the representatives.
  EXPECT_LT(large->size(), 2 * small->size());
}

// Hostile blobs found by fuzz/fractal_rule_set_blob_fuzzer.cc: decoded unchecked, each would
// overflow a signed integer (undefined behaviour); each must be refused with a Status.
std::string WithCrc(std::string body) {
  const uint32_t crc = Crc32(body);
  for (int i = 0; i < 4; ++i) body.push_back(static_cast<char>((crc >> (8 * i)) & 0xFFu));
  return body;
}

TEST(FractalBlob, HugeLayoutIsRejectedWithoutOverflow) {
  // The fuzzer's input (layout ny = 0x3b00, n = 0x1f0 << 16, ...): layout.dim() overflowed int.
  const unsigned char crash[] = {0x46, 0x52, 0x53, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x52, 0x53,
                                 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x3b, 0x00, 0x00, 0x00,
                                 0xf0, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00,
                                 0x00, 0x00, 0x00, 0x3b, 0x00, 0x00, 0x00, 0x3b, 0x00, 0x3b, 0x04,
                                 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0xef, 0xfe, 0xff,
                                 0xff, 0x00, 0x00, 0x00, 0x00, 0x29, 0x00, 0x3b};
  const std::string body(reinterpret_cast<const char*>(crash), sizeof(crash));
  EXPECT_FALSE(DecodeFractalRuleSet(WithCrc(body)).ok());

  BlobWriter w(std::string_view("FRS\0", 4), 1);
  for (int32_t v : {1 << 30, 1 << 30, 1, 1}) w.PutI32(v);  // ny, nu, n, m
  auto huge = DecodeFractalRuleSet(w.Finish());
  EXPECT_EQ(huge.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(huge.status().message().find("layout"), std::string::npos) << huge.status();
}

TEST(FractalBlob, MatrixShapeAndCountsCannotOverflow) {
  const IncrementalRules rules = CstrRules(300, 1.0, 5);
  auto s = ReduceRules(rules, FractalOptions{});
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_GT(s->size(), 1);
  // A column count whose product with the rows overflows int64 (undefined behaviour if
  // unchecked; the sanitizer build would report it).
  const std::string blob = EncodeFractalRuleSet(*s);
  // x's shape follows the header (8 bytes), the layout (16) and the options (4+8+8+1+8+8 = 37).
  const size_t cols_at = 8 + 16 + 37 + 8;
  ASSERT_GE(s->layout.dim(), 2);
  uint64_t rows_in_blob = 0;
  for (int i = 7; i >= 0; --i) {
    rows_in_blob = (rows_in_blob << 8) | static_cast<unsigned char>(blob[cols_at - 8 + i]);
  }
  ASSERT_EQ(rows_in_blob, static_cast<uint64_t>(s->layout.dim()));
  const uint64_t cols = uint64_t{1} << 62;
  std::string body = blob.substr(0, blob.size() - kBlobTrailerBytes);
  for (int i = 0; i < 8; ++i) body[cols_at + i] = static_cast<char>((cols >> (8 * i)) & 0xFF);
  EXPECT_FALSE(DecodeFractalRuleSet(WithCrc(body)).ok());

  // Counts whose sum would overflow int64 in rules_represented().
  FractalRuleSet many = *s;
  many.count[0] = std::numeric_limits<int64_t>::max();
  many.count[1] = std::numeric_limits<int64_t>::max();
  auto back = DecodeFractalRuleSet(EncodeFractalRuleSet(many));
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument) << back.status();
  EXPECT_TRUE(DecodeFractalRuleSet(EncodeFractalRuleSet(*s)).ok());
}

}  // namespace
}  // namespace fmpc
