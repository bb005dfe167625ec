#include "core/model/noise.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

// A slow first-order response to random steps, sampled with white noise of σ (scaled).
AlignedSegment SlowPlantWithNoise(double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> level(10.0, 90.0);
  std::normal_distribution<double> e(0.0, sigma * 100.0);
  Eigen::MatrixXd v(3000, 2);
  double y = 50.0, u = 50.0;
  for (Eigen::Index k = 0; k < v.rows(); ++k) {
    if (k % 40 == 0) u = level(rng);
    y = 0.97 * y + 0.03 * u;
    v(k, 0) = y + e(rng);
    v(k, 1) = u;
  }
  return AlignedSegment{0, 1'000'000, std::move(v)};
}

ModelSpec Spec() {
  return testing::SpecOf({{"y", {0.0, 100.0}}}, {{"u", {0.0, 100.0}}}, 1'000'000, 0, 0);
}

TEST(Noise, EstimateFindsTheMeasurementNoise) {
  for (double sigma : {0.005, 0.02, 0.05}) {
    const AlignedSegment seg = SlowPlantWithNoise(sigma, 7);
    const std::vector<double> s = EstimateOutputNoise(Spec(), {&seg, 1});
    ASSERT_EQ(s.size(), 1u);
    EXPECT_NEAR(s[0], sigma, 0.15 * sigma) << "sigma " << sigma;
  }
}

TEST(Noise, NoiseFreeDataGiveAlmostNone) {
  const AlignedSegment seg = SlowPlantWithNoise(0.0, 8);
  const std::vector<double> s = EstimateOutputNoise(Spec(), {&seg, 1});
  ASSERT_EQ(s.size(), 1u);
  EXPECT_LT(s[0], 1e-3);
}

}  // namespace
}  // namespace fmpc
