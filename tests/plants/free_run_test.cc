// The server's default model against the baseline a user would pick, on fresh runs of the
// identification design at and off the design point: orders from the data, predictor AUTO
// choosing on the build's own hold-out, the ARX fitted on the same rows. Free run is the model
// simulated from the run's first window on the measured inputs alone.
#include <cstdio>
#include <memory>

#include "core/model/model_pipeline.h"
#include "core/model/noise.h"
#include "core/model/orders.h"
#include "core/model/validation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "plants/identification.h"
#include "plants/scenario.h"

namespace fmpc {
namespace {

struct FreeRunCase {
  const char* scenario;
  double design;
  double off_design;
};

// Worst-output free-run RMSE, % of span, of the default model and of the ARX on the fresh runs
// at the design point and off it.
void ExpectNoWorseThanArx(const FreeRunCase& c) {
  absl::StatusOr<Scenario> scenario = FindScenario(c.scenario);
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<AlignedSegment> ident = IdentificationSegment(*scenario, c.design, 1);
  ASSERT_TRUE(ident.ok()) << ident.status();
  absl::StatusOr<ModelSpec> spec = PlantModelSpec(*scenario, 1, 1);
  ASSERT_TRUE(spec.ok()) << spec.status();
  absl::StatusOr<OrdersChoice> orders = ChooseOrders(*spec, {&*ident, 1});
  ASSERT_TRUE(orders.ok()) << orders.status();
  ModelDefinition d;
  d.spec = *spec;
  d.spec.output_order = orders->output_order;
  d.spec.input_order = orders->input_order;
  d.max_hold_us = 3 * d.spec.ts_us;
  d.predictor = PredictorKind::kAuto;
  d.eta_from_noise = true;
  absl::StatusOr<BuiltModel> built = BuildModelFromSegments(d, {*ident});
  ASSERT_TRUE(built.ok()) << built.status();
  absl::StatusOr<std::shared_ptr<const Predictor>> served = MakePredictor(d, built->encodings);
  ASSERT_TRUE(served.ok()) << served.status();
  ModelDefinition arx_definition = d;
  arx_definition.predictor = PredictorKind::kArx;
  absl::StatusOr<std::shared_ptr<const Predictor>> arx =
      MakePredictor(arx_definition, built->encodings);
  ASSERT_TRUE(arx.ok()) << arx.status();
  for (double dist : {c.design, c.off_design}) {
    absl::StatusOr<AlignedSegment> fresh = IdentificationSegment(*scenario, dist, 101);
    ASSERT_TRUE(fresh.ok()) << fresh.status();
    const PredictorScore m = ScorePredictor(**served, {&*fresh, 1}, d.spec, d.validation);
    const PredictorScore a = ScorePredictor(**arx, {&*fresh, 1}, d.spec, d.validation);
    if (dist == c.design) std::printf("%s\n", built->validation.note.c_str());
    std::printf(
        "%s at %g: n %d, m %d, served %s: free run %.3g %% (ARX %.3g %%), %d-step %.3g %% "
        "(ARX %.3g %%)\n",
        c.scenario, dist, d.spec.output_order, d.spec.input_order,
        PredictorKindName(built->encodings.served), m.worst_pct.free_run, a.worst_pct.free_run,
        d.validation.horizon, m.worst_pct.horizon, a.worst_pct.horizon);
    EXPECT_LE(m.worst_pct.free_run, a.worst_pct.free_run + kGateFloorPct) << "at " << dist;
  }
}

TEST(FreeRun, NoWorseThanArxCstr) { ExpectNoWorseThanArx({"ident_cstr", 1.0, 1.05}); }
TEST(FreeRun, NoWorseThanArxHeater) { ExpectNoWorseThanArx({"ident_heater", 20.0, 25.0}); }
TEST(FreeRun, NoWorseThanArxColumn) { ExpectNoWorseThanArx({"ident_column", 0.3, 0.25}); }
TEST(FreeRun, NoWorseThanArxSaturatingLevel) {
  ExpectNoWorseThanArx({"ident_wiener_hammerstein", 0.0, 1.0});
}

// The heater's run has 2 % measurement noise: the estimate finds it, and the noise floor it sets
// reduces R2 by more than half even with n = m = 3 (with η 1e-4 noise keeps |S| near |R2|).
TEST(Noise, NoisyHeaterIsReducedByHalf) {
  absl::StatusOr<Scenario> scenario = FindScenario("ident_heater");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<AlignedSegment> ident = IdentificationSegment(*scenario, 20.0, 1);
  ASSERT_TRUE(ident.ok()) << ident.status();
  ModelDefinition d;
  absl::StatusOr<ModelSpec> spec = PlantModelSpec(*scenario, 3, 3);
  ASSERT_TRUE(spec.ok()) << spec.status();
  d.spec = *spec;
  d.max_hold_us = 3 * d.spec.ts_us;
  d.validation.holdout_fraction = 0.0;
  const std::vector<double> sigma = EstimateOutputNoise(d.spec, {&*ident, 1});
  ASSERT_EQ(sigma.size(), 1u);
  EXPECT_NEAR(sigma[0], 0.02, 0.004);
  d.eta_from_noise = false;
  absl::StatusOr<BuiltModel> fixed = BuildModelFromSegments(d, {*ident});
  ASSERT_TRUE(fixed.ok()) << fixed.status();
  d.eta_from_noise = true;
  absl::StatusOr<BuiltModel> floored = BuildModelFromSegments(d, {*ident});
  ASSERT_TRUE(floored.ok()) << floored.status();
  std::printf("|R2| %lld, |S| %lld with eta 1e-4, %lld with the noise floor (%s)\n",
              static_cast<long long>(fixed->statistics.incremental_rule_count),
              static_cast<long long>(fixed->statistics.fractal_rule_count),
              static_cast<long long>(floored->statistics.fractal_rule_count),
              floored->validation.note.c_str());
  EXPECT_GT(fixed->statistics.fractal_rule_count, fixed->statistics.incremental_rule_count / 2);
  EXPECT_LE(floored->statistics.fractal_rule_count, floored->statistics.incremental_rule_count / 2);
  EXPECT_THAT(floored->validation.note, ::testing::HasSubstr("measurement noise"));
}

}  // namespace
}  // namespace fmpc
