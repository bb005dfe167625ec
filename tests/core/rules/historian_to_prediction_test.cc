// End to end inside core: historian samples → aligned segments → R1 → RawRulePredictor, checked
// against the plant on data the rules were not built from.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "core/timeseries/time_grid.h"
#include "gtest/gtest.h"
#include "testing/staircase_plant.h"

namespace fmpc {
namespace {

constexpr int64_t kTs = 2'000'000;  // 2 s

// Historian samples of the staircase plant on the 2 s grid, shuffled, with occasional BAD
// samples.
std::vector<Sample> PlantSamples(int n, unsigned seed, std::vector<double>* y_out,
                                 std::vector<double>* u_out) {
  std::mt19937 rng(seed);
  const testing::StaircaseRun run = testing::RunStaircasePlant(n, &rng);
  std::vector<Sample> s;
  for (int k = 0; k < n; ++k) {
    y_out->push_back(run.y[k]);
    u_out->push_back(run.u[k]);
    const Quality q = (k % 397 == 200) ? Quality::kBad : Quality::kGood;
    s.push_back({0, k * kTs, run.y[k], q});
    s.push_back({1, k * kTs, run.u[k], Quality::kGood});
  }
  std::shuffle(s.begin(), s.end(), rng);
  return s;
}

TEST(HistorianToPrediction, RulesFromHistorianSamplesPredictHeldOutData) {
  std::vector<double> y, u;
  const std::vector<Sample> samples = PlantSamples(6000, 1, &y, &u);
  GridOptions grid;
  grid.ts_us = kTs;
  grid.max_hold_us = 0;  // a BAD sample splits the series
  AlignmentSummary align;
  auto segments = AlignToGrid(samples, 2, grid, &align);
  ASSERT_TRUE(segments.ok()) << segments.status();
  EXPECT_GT(align.segments, 10);  // the BAD samples split it
  EXPECT_GT(align.out_of_order, 0);

  ModelSpec spec;
  spec.output_tags = {"TI-101"};
  spec.input_tags = {"FIC-7.OP"};
  spec.output_ranges = {{400.0, 440.0}};
  spec.input_ranges = {{0.0, 100.0}};
  spec.ts_us = kTs;
  spec.output_order = 1;
  spec.input_order = 1;
  spec.rules.quantization_step = 0.01;
  spec.rules.alpha = 0.0;
  // A support of a few cells: with random input levels most held-out (u_k, u_{k−1}) pairs were
  // never seen exactly, and R1 can only interpolate between rules it has.
  spec.rules.beta = 0.04;
  RawRuleBuildSummary build;
  auto rules = RawRuleSet::Build(spec, *segments, &build);
  ASSERT_TRUE(rules.ok()) << rules.status();
  EXPECT_LT(build.rules, build.windows);  // quantization merged some windows
  const RawRulePredictor predictor(*std::move(rules));

  // Held out: a fresh trajectory, 10-step predictions from many starting points.
  std::vector<double> yt, ut;
  PlantSamples(1200, 2, &yt, &ut);
  double sq = 0.0, sq_hold = 0.0;
  int count = 0, extrapolated = 0;
  for (int k = 5; k + 10 < 1200; k += 23) {
    History h;
    h.y.resize(1, 2);
    h.y << yt[static_cast<size_t>(k - 1)], yt[static_cast<size_t>(k)];
    h.u.resize(1, 1);
    h.u << ut[static_cast<size_t>(k - 1)];
    Eigen::MatrixXd plan(1, 10), pred;
    for (int i = 0; i < 10; ++i) plan(0, i) = ut[static_cast<size_t>(k + i)];
    PredictionQuality q;
    ASSERT_TRUE(predictor.Predict(h, plan, &pred, nullptr, &q).ok());
    extrapolated += q.extrapolated_steps;
    for (int i = 0; i < 10; ++i) {
      const double truth = yt[static_cast<size_t>(k + 1 + i)];
      sq += (pred(0, i) - truth) * (pred(0, i) - truth);
      sq_hold += (yt[static_cast<size_t>(k)] - truth) * (yt[static_cast<size_t>(k)] - truth);
      ++count;
    }
  }
  const double rmse = std::sqrt(sq / count) / 40.0;  // scaled units
  const double rmse_hold = std::sqrt(sq_hold / count) / 40.0;
  EXPECT_LT(rmse, 0.02) << "hold-last-value RMSE " << rmse_hold;
  EXPECT_LT(rmse, 0.25 * rmse_hold);
  EXPECT_LT(extrapolated, count / 10) << "rmse " << rmse;
}

}  // namespace
}  // namespace fmpc
